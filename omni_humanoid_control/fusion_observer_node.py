"""fusion_observer: eqs 18-27, the encoder and IMU observers and Prop. 4's yaw fusion.

Subscribes /encoders (JointState wheel angles from quantised pulses; a dropout has no
positions) and /imu (gyro z, absolute yaw in the orientation, body acceleration). It
takes the samples in stamp order, the IMU first at equal stamps (``core.sensor_merge``),
and publishes for every stamp, stamped with it, while the encoders are fresh:

* /observer/accel (AccelStamped in ``odom``): the accelerometer rotated by the fused yaw;
* /observer/odom (nav_msgs/Odometry, ``odom`` -> ``base_link``): fused x, y, yaw, the
  body twist, and covariances.

Samples with non-finite fields or out-of-order stamps are dropped (counted on
/diagnostics). A stale sensor is reported on /diagnostics and its covariance entries are
set to :data:`UNKNOWN_VARIANCE`. The math is ``observer.FusionObserver``.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np

from omni_humanoid_control.core.encoder_odometry import OdometryCorrection
from omni_humanoid_control.core.kinematics import (
    BaseKinematics,
    KinematicsMode,
    yaw_from_quaternion,
)
from omni_humanoid_control.core.observer import Estimate, FusionObserver, Sensor
from omni_humanoid_control.core.robot_config import load_robot_config
from omni_humanoid_control.core.sensor_merge import SampleMerge
from omni_humanoid_control.core.ticks import NS_PER_S
from omni_humanoid_control.core.yaw_fusion import FusionMode
from omni_humanoid_control.observer_config import FusionObserverConfig
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import (
    named_values,
    ns_to_stamp,
    planar_bytes,
    planar_covariance,
    planar_odometry_bytes,
)
from omni_humanoid_ros.diagnostics import Level, diagnostic_array
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import ParameterError
from omni_humanoid_ros.runtime import LeanNode

#: Variance reported for a quantity whose sensor is stale or that is not modelled.
UNKNOWN_VARIANCE = 1e6


class FusionObserverNode(LeanNode):
    """Thin wrapper of :class:`observer.FusionObserver`, fed in stamp order (sensor_merge)."""

    def __init__(self) -> None:
        super().__init__("fusion_observer")
        self.drop_clock()  # every output carries its input's stamp
        self.config = config = FusionObserverConfig.declare(self)
        self.lockstep = config.lockstep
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
        self.merge = SampleMerge((Sensor.IMU.value, Sensor.ENCODERS.value),
                                 lockstep=config.lockstep, grace_s=config.input_grace_s)
        self.rejected = {Sensor.ENCODERS: 0, Sensor.IMU: 0}
        self.stale: frozenset[Sensor] = frozenset()
        self.odom_pub = self.publisher(topics.OBSERVER_ODOM)
        self.accel_pub = self.publisher(topics.OBSERVER_ACCEL)
        self.diag_pub = self.publisher(topics.DIAGNOSTICS)
        for sensor, topic in ((Sensor.ENCODERS, topics.ENCODERS), (Sensor.IMU, topics.IMU)):
            self.subscribe(topic, partial(self._push, sensor.value), raw=True)
        self.every(1.0, self._publish_diagnostics)
        table = "none" if correction is None else f"{correction.directions_rad.size} directions"
        self.get_logger().info(f"fusion_observer: {mode.value} fusion, {kinematics_mode.value} "
                               f"kinematics, odometry direction table: {table}, start pose "
                               f"{[x, y, yaw]}" + (", lockstep" if config.lockstep else ""))

    def _push(self, stream: str, data: bytes) -> None:
        try:
            msg = (cdr.decode_imu(data) if stream == Sensor.IMU.value
                   else cdr.decode_joint_state(data))
        except ValueError:
            self.rejected[Sensor(stream)] += 1
            return
        self.merge.push(stream, msg.stamp_ns, msg)

    def wake_at_s(self) -> float | None:
        return self.merge.wall_deadline()

    def on_wake(self, now_s: float) -> None:
        for released in self.merge.release(now_s):
            for stream, msg in released.samples:
                if stream == Sensor.IMU.value:
                    self._take_imu(msg)
                else:
                    self._take_encoders(msg)
            estimate = self.observer.estimate()
            if estimate is None:
                continue
            self.stale = self.observer.stale_sensors(estimate.t, self.config.stale_timeout_s)
            if Sensor.ENCODERS not in self.stale:  # no odometry without the encoders
                self._publish(estimate, released.stamp_ns)

    def _take_encoders(self, msg: cdr.JointStateData) -> None:
        try:
            angles = named_values(msg.name, msg.position, self.wheel_names)
        except ValueError:
            angles = np.full(4, math.nan)  # a dropout (no positions) or a bad sample
        if not self.observer.update_encoders(msg.stamp_ns / NS_PER_S, angles):
            self.rejected[Sensor.ENCODERS] += 1

    def _take_imu(self, msg: cdr.ImuData) -> None:
        qx, qy, qz, qw = msg.orientation
        accepted = self.observer.update_imu(
            msg.stamp_ns / NS_PER_S, msg.angular_velocity[2],
            float(yaw_from_quaternion(qx, qy, qz, qw)), msg.linear_acceleration[:2])
        if not accepted:
            self.rejected[Sensor.IMU] += 1

    def _publish(self, e: Estimate, stamp_ns: int) -> None:
        enc_stale = Sensor.ENCODERS in self.stale
        imu_stale = Sensor.IMU in self.stale
        pos_var = UNKNOWN_VARIANCE if enc_stale else self.config.position_std_m ** 2
        vel_var = UNKNOWN_VARIANCE if enc_stale else self.config.velocity_std_m_s ** 2
        yaw_var = UNKNOWN_VARIANCE if (enc_stale and imu_stale) else e.yaw_var
        wz_var = UNKNOWN_VARIANCE if not math.isfinite(e.wz_var) else e.wz_var
        # The acceleration first: the acceleration loop wakes for the odometry.
        self.accel_pub.publish(planar_bytes(stamp_ns, (e.ax, e.ay, 0.0)))
        self.odom_pub.publish(planar_odometry_bytes(
            stamp_ns, (e.x, e.y, e.yaw), (e.vx_body, e.vy_body, e.wz),
            planar_covariance(pos_var, pos_var, yaw_var, UNKNOWN_VARIANCE),
            planar_covariance(vel_var, vel_var, wz_var, UNKNOWN_VARIANCE)))

    def _publish_diagnostics(self) -> None:
        stale = sorted(s.value for s in self.stale)
        dropped = {s: self.rejected[s] + self.merge.dropped[s.value] for s in Sensor}
        values = {
            "fusion_mode": self.config.fusion_mode,
            "stale_sensors": ",".join(stale),
            "dropped_encoder_samples": str(dropped[Sensor.ENCODERS]),
            "dropped_imu_samples": str(dropped[Sensor.IMU]),
            "gyro_bias_rad_s": f"{self.observer.gyro_bias_rad_s:.6f}",
        }
        self.diag_pub.publish(diagnostic_array(
            self.get_name(), Level.ERROR if stale else Level.OK,
            f"stale: {', '.join(stale)}" if stale else "ok", values,
            ns_to_stamp(self.merge.released_ns or 0)))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``fusion_observer``."""
    return run_node(FusionObserverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
