"""fusion_observer: eqs 18-27, the encoder and IMU observers and Prop. 4's yaw fusion.

Subscribes /encoders (JointState wheel angles from quantised pulses) and /imu (gyro z,
absolute yaw in the orientation, body acceleration). Publishes on every encoder sample:

* /observer/odom (nav_msgs/Odometry, ``odom`` -> ``base_link``): fused x, y, yaw, the
  body twist, and covariances;
* /observer/accel (AccelStamped in ``odom``): the accelerometer rotated by the fused yaw.

Samples with non-finite fields or out-of-order stamps are dropped (counted on
/diagnostics). A stale sensor is reported on /diagnostics and its covariance entries are
set to :data:`UNKNOWN_VARIANCE`. The math is ``observers.FusionObserver``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState

from omni_humanoid_control.core.encoder_odometry import OdometryCorrection
from omni_humanoid_control.core.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_control.core.observer import Estimate, FusionObserver, Sensor
from omni_humanoid_control.core.robot_config import load_robot_config
from omni_humanoid_control.core.yaw_fusion import FusionMode, SensorVariances
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import (
    accel_stamped,
    joint_values,
    quaternion_from_yaw,
    s_to_stamp,
    stamp_to_s,
    yaw_from_quaternion,
)
from omni_humanoid_ros.diagnostics import Level, diagnostic_array
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import ParameterError, RobotConfigParam, param
from omni_humanoid_ros.qos import profile_for

#: Variance reported for a quantity whose sensor is stale or that is not modelled.
UNKNOWN_VARIANCE = 1e6

@dataclass(frozen=True, kw_only=True)
class FusionObserverConfig(RobotConfigParam):
    """fusion_observer's parameters (config/observer.yaml)."""

    kinematics_mode: str = param(
        "physical", "Base model: 'physical' (with robot.yaml's calibrated axis gains and "
        "odometry direction table) or 'paper' (eqs 9-10 as printed, uncalibrated).")
    fusion_mode: str = param(
        "filter", "'filter' (default): eq 26 made recursive, a Kalman filter of yaw and gyro "
        "bias on the gyro and the absolute yaw; 'variance': inverse-variance weights; "
        "'paper': equal weights (eqs 26-27 as printed).")
    initial_pose: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), "Start pose in odom: [x m, y m, yaw rad].")
    yaw_encoder_std_rad: float = param(
        0.05, "Encoder yaw std (rad): it drifts with roller slip, so over a run it is "
        "worth less than the compass.", 1e-6, 10.0)
    yaw_absolute_std_rad: float = param(0.01, "Absolute-yaw (compass) std (rad).", 1e-6, 10.0)
    yaw_gyro_std_rad: float = param(
        0.05, "Integrated-gyro yaw std (rad): it drifts with the bias left after the "
        "zero-velocity update.", 1e-6, 10.0)
    rate_encoder_std: float = param(0.02, "Encoder yaw-rate std (rad/s).", 1e-6, 10.0)
    rate_absolute_std: float = param(
        0.5, "Std of the absolute yaw's derivative (rad/s).", 1e-6, 100.0)
    rate_gyro_std: float = param(0.01, "Gyro rate std (rad/s).", 1e-6, 10.0)
    position_std_m: float = param(
        0.01, "Reported x/y std (m); position variance is not modelled.", 1e-6, 10.0)
    velocity_std_m_s: float = param(0.01, "Reported vx/vy std (m/s).", 1e-6, 10.0)
    stale_timeout_s: float = param(
        0.2, "A sensor silent this long (sim time) is stale.", 0.01, 5.0)
    gyro_bias_time_constant_s: float = param(
        1.0, "Zero-velocity update of the gyro bias while the encoders show the base at "
        "rest (time constant, s), in fusion modes variance and paper (filter estimates "
        "the bias itself); 0 integrates the raw gyro as the paper does.", 0.0, 100.0)
    yaw_process_std_rad_sqrt_s: float = param(
        0.005, "fusion_mode 'filter': the yaw's process noise (gyro noise, rad/sqrt(s)); "
        "smaller trusts the gyro longer.", 1e-5, 1.0)
    bias_process_std_rad_s_sqrt_s: float = param(
        0.001, "fusion_mode 'filter': random walk of the gyro bias (rad/s/sqrt(s)).",
        1e-6, 1.0)
    encoder_rate_stride: int = param(
        3, "Samples between the three points of eq 19 for the published velocity "
        "(1 = consecutive; 3 = 12 ms at 250 Hz, three times less quantisation noise).",
        1, 50)

    def __post_init__(self) -> None:
        KinematicsMode(self.kinematics_mode)
        FusionMode(self.fusion_mode)
        if len(self.initial_pose) != 3:
            raise ValueError(f"initial_pose must be [x, y, yaw], got {list(self.initial_pose)}")

    @property
    def variances(self) -> SensorVariances:
        """The fusion's source variances, from the stds."""
        return SensorVariances(
            yaw_encoder_rad2=self.yaw_encoder_std_rad ** 2,
            yaw_absolute_rad2=self.yaw_absolute_std_rad ** 2,
            yaw_gyro_rad2=self.yaw_gyro_std_rad ** 2,
            rate_encoder=self.rate_encoder_std ** 2,
            rate_absolute=self.rate_absolute_std ** 2,
            rate_gyro=self.rate_gyro_std ** 2,
        )


class FusionObserverNode(Node):
    """Thin wrapper of :class:`observer.FusionObserver`."""

    def __init__(self) -> None:
        super().__init__("fusion_observer")
        self.config = config = FusionObserverConfig.declare(self)
        robot = load_robot_config(config.robot_config or None)
        kinematics_mode = KinematicsMode(config.kinematics_mode)
        kinematics = BaseKinematics.from_geometry(robot.base, kinematics_mode)
        correction = (OdometryCorrection.from_geometry(robot.base)
                      if kinematics_mode is KinematicsMode.PHYSICAL else None)
        mode = FusionMode(config.fusion_mode)
        x, y, yaw = (float(v) for v in config.initial_pose)
        try:
            self.observer = FusionObserver(
                kinematics.forward_matrix, config.variances, mode=mode,
                initial_pose=(x, y, yaw),
                gyro_bias_time_constant_s=config.gyro_bias_time_constant_s,
                encoder_rate_stride=config.encoder_rate_stride,
                odometry_correction=correction,
                yaw_process_std_rad_sqrt_s=config.yaw_process_std_rad_sqrt_s,
                bias_process_std_rad_s_sqrt_s=config.bias_process_std_rad_s_sqrt_s)
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        self.wheel_names = list(robot.base.wheel_names)
        self.dropped = {Sensor.ENCODERS: 0, Sensor.IMU: 0}
        self.stale: frozenset[Sensor] = frozenset()
        self.odom_pub = self.create_publisher(
            Odometry, topics.OBSERVER_ODOM.name, profile_for(topics.OBSERVER_ODOM.qos))
        self.accel_pub = self.create_publisher(
            AccelStamped, topics.OBSERVER_ACCEL.name, profile_for(topics.OBSERVER_ACCEL.qos))
        self.diag_pub = self.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS.name, profile_for(topics.DIAGNOSTICS.qos))
        self.create_subscription(JointState, topics.ENCODERS.name, self._on_encoders,
                                 profile_for(topics.ENCODERS.qos))
        self.create_subscription(Imu, topics.IMU.name, self._on_imu, profile_for(topics.IMU.qos))
        self.create_timer(1.0, self._publish_diagnostics)
        table = "none" if correction is None else f"{correction.directions_rad.size} directions"
        self.get_logger().info(f"fusion_observer: {mode.value} fusion, {kinematics_mode.value} "
                               f"kinematics, odometry direction table: {table}, start pose "
                               f"{[x, y, yaw]}")

    def _on_encoders(self, msg: JointState) -> None:
        try:
            angles = joint_values(msg, self.wheel_names)
        except ValueError:
            angles = np.full(4, math.nan)  # counted as dropped below
        if not self.observer.update_encoders(stamp_to_s(msg.header.stamp), angles):
            self.dropped[Sensor.ENCODERS] += 1
            return
        estimate = self.observer.estimate()
        if estimate is not None:
            self._publish(estimate)

    def _on_imu(self, msg: Imu) -> None:
        accel = (msg.linear_acceleration.x, msg.linear_acceleration.y)
        accepted = self.observer.update_imu(
            stamp_to_s(msg.header.stamp), msg.angular_velocity.z,
            yaw_from_quaternion(msg.orientation), accel)
        if not accepted:
            self.dropped[Sensor.IMU] += 1

    def _publish(self, e: Estimate) -> None:
        self.stale = self.observer.stale_sensors(e.t, self.config.stale_timeout_s)
        stamp = s_to_stamp(e.t)
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id = stamp, "odom"
        odom.child_frame_id = "base_link"
        odom.pose.pose.position.x, odom.pose.pose.position.y = e.x, e.y
        odom.pose.pose.orientation = quaternion_from_yaw(e.yaw)
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = e.vx_body, e.vy_body
        odom.twist.twist.angular.z = e.wz
        enc_stale = Sensor.ENCODERS in self.stale
        imu_stale = Sensor.IMU in self.stale
        pos_var = UNKNOWN_VARIANCE if enc_stale else self.config.position_std_m ** 2
        vel_var = UNKNOWN_VARIANCE if enc_stale else self.config.velocity_std_m_s ** 2
        yaw_var = UNKNOWN_VARIANCE if (enc_stale and imu_stale) else e.yaw_var
        wz_var = UNKNOWN_VARIANCE if not math.isfinite(e.wz_var) else e.wz_var
        # 6x6 row-major (x, y, z, roll, pitch, yaw); z, roll and pitch are not estimated.
        odom.pose.covariance = _diagonal(pos_var, pos_var, yaw_var)
        odom.twist.covariance = _diagonal(vel_var, vel_var, wz_var)
        self.odom_pub.publish(odom)
        self.accel_pub.publish(accel_stamped(stamp, "odom", np.array([e.ax, e.ay, 0.0])))

    def _publish_diagnostics(self) -> None:
        stale = sorted(s.value for s in self.stale)
        values = {
            "fusion_mode": self.config.fusion_mode,
            "stale_sensors": ",".join(stale),
            "dropped_encoder_samples": str(self.dropped[Sensor.ENCODERS]),
            "dropped_imu_samples": str(self.dropped[Sensor.IMU]),
            "gyro_bias_rad_s": f"{self.observer.gyro_bias_rad_s:.6f}",
        }
        self.diag_pub.publish(diagnostic_array(
            self.get_name(), Level.ERROR if stale else Level.OK,
            f"stale: {', '.join(stale)}" if stale else "ok", values,
            self.get_clock().now().to_msg()))


def _diagonal(a: float, b: float, yaw: float) -> list[float]:
    cov = [0.0] * 36
    cov[0], cov[7], cov[35] = a, b, yaw
    cov[14] = cov[21] = cov[28] = UNKNOWN_VARIANCE
    return cov


def main(args: list[str] | None = None) -> int:
    """Entry point of ``fusion_observer``."""
    return run_node(FusionObserverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
