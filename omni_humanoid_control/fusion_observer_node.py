"""fusion_observer: eqs 18-27, the encoder and IMU observers and Prop. 4's yaw fusion.

Subscribes /encoders (JointState wheel angles from quantised pulses; a dropout has no
positions) and /imu (gyro z, absolute yaw in the orientation, body acceleration). It
takes the samples in stamp order, the IMU first at equal stamps (``core.sensor_merge``),
and publishes for every stamp, stamped with it, while the encoders are fresh:

* /observer/accel (AccelStamped in ``odom``): the accelerometer rotated by the fused yaw;
* /odom: the same estimate, ``odom`` -> ``base_footprint`` (REP-105); /tf of it only where
  tf2_msgs is importable (:mod:`omni_humanoid_ros.tf`);
* /observer/odom (nav_msgs/Odometry, ``odom`` -> ``base_link``): fused x, y, yaw, the
  body twist, and covariances.

Samples with non-finite fields or out-of-order stamps are dropped, and so are encoder
samples implying a wheel speed the motors cannot reach; a counter reset re-baselines the
odometry (``core.sensor_checks``). An IMU field whose covariance is marked -1 (not
provided) or has a negative variance is ignored, the rest of the sample used. Every
rejection is counted by sensor and reason on /diagnostics (once per second of wall time,
whatever the inputs do); a stale sensor is named there (level ERROR) and its covariance
entries are set to :data:`UNKNOWN_VARIANCE`. The math is ``observer.FusionObserver``.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

from omni_humanoid_control.config import FusionObserverConfig
from omni_humanoid_core import frames
from omni_humanoid_core.checks import all_finite
from omni_humanoid_core.kinematics import (
    BaseKinematics,
    KinematicsMode,
    yaw_from_quaternion,
)
from omni_humanoid_core.observer import Estimate, FusionObserver, Sensor
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.param_schema import ParameterError
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_core.roller_phase import RollerPhaseForward
from omni_humanoid_core.sensor_checks import Verdict, imu_fields
from omni_humanoid_core.sensor_merge import SampleMerge
from omni_humanoid_core.stream_gate import PublisherGate, StampGate
from omni_humanoid_core.ticks import NS_PER_S
from omni_humanoid_core.yaw_fusion import FusionMode
from omni_humanoid_ros import cdr, tf, topics
from omni_humanoid_ros.conversions import (
    named_values,
    planar_bytes,
    planar_covariance,
    planar_odometry_bytes,
)
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report, Silence
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.runtime import LeanNode

#: Variance reported for a quantity whose sensor is stale or that is not modelled.
UNKNOWN_VARIANCE = 1e6
#: The silence watched on /diagnostics: of both sensors at once.
SENSOR_SAMPLES = "sensor samples"


class FusionObserverNode(LeanNode):
    """Thin wrapper of :class:`observer.FusionObserver`, fed in stamp order (sensor_merge)."""

    def __init__(self) -> None:
        super().__init__("fusion_observer")
        self.drop_clock()  # every output carries its input's stamp
        self.config = config = declare_config(FusionObserverConfig, self)
        self.lockstep = config.lockstep
        robot = load_robot_config(config.robot_config or None)
        kinematics_mode = KinematicsMode(config.kinematics_mode)
        kinematics = BaseKinematics.from_geometry(robot.base, kinematics_mode)
        correction = (OdometryCorrection.from_geometry(
            robot.base, roller_phase=config.odometry_roller_phase)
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
                bias_process_std_rad_s_sqrt_s=config.bias_process_std_rad_s_sqrt_s,
                max_wheel_rate_rad_s=config.encoder_rate_margin
                * robot.base.max_wheel_speed_rad_s,
                odometry_lag_s=(robot.base.odometry_lag_s if correction is not None
                                and config.odometry_lag_compensation else 0.0),
                missed_pulse_probability=config.encoder_missed_pulse_probability,
                roller_phase=(RollerPhaseForward(robot.base) if correction is not None
                              and config.odometry_roller_phase else None))
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        self.wheel_names = list(robot.base.wheel_names)
        self.merge = SampleMerge((Sensor.IMU.value, Sensor.ENCODERS.value),
                                 lockstep=config.lockstep, grace_s=config.input_grace_s)
        self.stale: frozenset[Sensor] = frozenset()
        self.odom_pub = self.publisher(topics.OBSERVER_ODOM)
        self.ros_odom_pub = self.publisher(topics.ODOM)
        self.tf = tf.TfPublisher(self)
        self.base_height_m = frames.base_height_m(robot)
        self.accel_pub = self.publisher(topics.OBSERVER_ACCEL)
        # Verdicts are counted as encoders_implausible_jump, and new ones listed as "in the
        # last period: 1 encoders implausible_jump" (docs/faults.md).
        self.diagnostics = DiagnosticsReporter(
            self, self._report, inputs=[Silence(SENSOR_SAMPLES, "sensors_silent_s")],
            stamp_ns=lambda: self.merge.released_ns or 0, count_key="{source}_{reason}",
            counted="in the last period: ")
        # Each stream: the publisher it started with, stamps that go on (core.stream_gate).
        self.publisher_gates = {s.value: PublisherGate(
            handover=config.publisher_handover_samples) for s in Sensor}
        self.stamp_gates = {s.value: StampGate(config.stream_max_gap_s) for s in Sensor}
        self.sensor_topics = {Sensor.ENCODERS.value: topics.ENCODERS.name,
                              Sensor.IMU.value: topics.IMU.name}
        for sensor, topic in ((Sensor.ENCODERS, topics.ENCODERS), (Sensor.IMU, topics.IMU)):
            self.subscribe(topic, partial(self._push, sensor.value), raw=True)
        table = "none" if correction is None else f"{correction.directions_rad.size} directions"
        lag_s = self.observer.odometry_lag_s
        self.get_logger().info(f"fusion_observer: {mode.value} fusion, {kinematics_mode.value} "
                               f"kinematics, odometry direction table: {table}, odometry "
                               f"lag {lag_s * 1e3:.1f} ms, missed pulses compensated "
                               f"{config.encoder_missed_pulse_probability:g}, start pose "
                               f"{[x, y, yaw]}" + (", lockstep" if config.lockstep else ""))

    def _push(self, stream: str, data: bytes, info: dict[str, Any]) -> None:
        try:
            msg = (cdr.decode_imu(data) if stream == Sensor.IMU.value
                   else cdr.decode_joint_state(data))
        except ValueError:
            self.diagnostics.count(stream, Verdict.MALFORMED.value)
            return
        self.diagnostics.received(SENSOR_SAMPLES)
        stamp = self.stamp_gates[stream]
        newest = stamp.newest_s
        if newest is not None and msg.stamp_ns / NS_PER_S <= newest:
            self.diagnostics.count(stream, Verdict.OUT_OF_ORDER.value)
            return
        if not self.publisher_gates[stream].admit(info.get("publication_sequence_number")):
            # Dropped whole; counted by what is wrong with it, if anything, else as foreign.
            self.diagnostics.count(stream, self._format_fault(stream, msg)
                                   or Verdict.FOREIGN.value)
            return
        outcome = stamp.admit(msg.stamp_ns / NS_PER_S)
        if outcome != StampGate.TAKEN:
            self.diagnostics.count(stream, outcome)
        elif not self.merge.push(stream, msg.stamp_ns, msg):
            self.diagnostics.count(stream, Verdict.OUT_OF_ORDER.value)

    def _format_fault(self, stream: str, msg: Any) -> str | None:
        """What a sample's content alone makes of it (as :meth:`_take_encoders` and
        :meth:`_take_imu` would count it), or None if it is well formed."""
        if stream == Sensor.ENCODERS.value:
            if not msg.position:
                return Verdict.DROPOUT.value
            try:
                named_values(msg.name, msg.position, self.wheel_names)
            except ValueError:
                return Verdict.MALFORMED.value
            return None
        fields = imu_fields(msg.orientation_covariance, msg.angular_velocity_covariance,
                            msg.linear_acceleration_covariance)
        used = [value for value, ok in ((msg.orientation, fields.orientation),
                                        (msg.angular_velocity, fields.angular_velocity),
                                        (msg.linear_acceleration, fields.linear_acceleration))
                if ok]
        return None if all_finite(msg.stamp_ns, *used) else Verdict.NON_FINITE.value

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
            # No odometry without the encoders, and a stamp is published once (a repeat
            # brings a passed-over sample: the loops would drop its stamp as out of order).
            if Sensor.ENCODERS not in self.stale and not released.repeat:
                self._publish(estimate, released.stamp_ns)

    def _take_encoders(self, msg: cdr.JointStateData) -> None:
        if not msg.position:  # a dropout: the sample of this stamp is lost
            self._count(Sensor.ENCODERS, Verdict.DROPOUT)
            return
        try:
            angles = named_values(msg.name, msg.position, self.wheel_names)
        except ValueError:
            self._count(Sensor.ENCODERS, Verdict.MALFORMED)
            return
        verdict = self.observer.update_encoders(msg.stamp_ns / NS_PER_S, angles)
        self._count(Sensor.ENCODERS, verdict)

    def _take_imu(self, msg: cdr.ImuData) -> None:
        qx, qy, qz, qw = msg.orientation
        fields = imu_fields(msg.orientation_covariance, msg.angular_velocity_covariance,
                            msg.linear_acceleration_covariance)
        verdict = self.observer.update_imu(
            msg.stamp_ns / NS_PER_S, msg.angular_velocity[2],
            float(yaw_from_quaternion(qx, qy, qz, qw)), msg.linear_acceleration[:2], fields)
        self._count(Sensor.IMU, verdict)

    def _count(self, sensor: Sensor, verdict: Verdict) -> None:
        if verdict is not Verdict.ACCEPTED:
            self.diagnostics.count(sensor.value, verdict.value)
        if verdict is Verdict.REBASELINED:
            self.get_logger().warning("/encoders: counter reset detected; odometry re-baselined")

    def _publish(self, e: Estimate, stamp_ns: int) -> None:
        enc_stale = Sensor.ENCODERS in self.stale
        imu_stale = Sensor.IMU in self.stale
        pos_var = UNKNOWN_VARIANCE if enc_stale else self.config.position_std_m ** 2
        vel_var = UNKNOWN_VARIANCE if enc_stale else self.config.velocity_std_m_s ** 2
        yaw_var = UNKNOWN_VARIANCE if (enc_stale and imu_stale) else e.yaw_var
        wz_var = UNKNOWN_VARIANCE if not math.isfinite(e.wz_var) else e.wz_var
        # The acceleration first: the acceleration loop wakes for the odometry.
        self.accel_pub.publish(planar_bytes(stamp_ns, (e.ax, e.ay, 0.0)))
        pose_cov = planar_covariance(pos_var, pos_var, yaw_var, UNKNOWN_VARIANCE)
        twist_cov = planar_covariance(vel_var, vel_var, wz_var, UNKNOWN_VARIANCE)
        odom = planar_odometry_bytes(stamp_ns, (e.x, e.y, e.yaw), (e.vx_body, e.vy_body, e.wz),
                                     pose_cov, twist_cov)
        self.odom_pub.publish(odom)
        # /odom (REP-105): the same estimate, odom -> base_footprint (the pose is planar).
        self.ros_odom_pub.publish(planar_odometry_bytes(
            stamp_ns, (e.x, e.y, e.yaw), (e.vx_body, e.vy_body, e.wz), pose_cov, twist_cov,
            frames.BASE_FOOTPRINT))
        if self.tf.enabled:
            self.tf.publish(tf.estimate_tf_bytes(odom, self.base_height_m))

    def _report(self) -> Report:
        """The observer's part of its /diagnostics (a stale sensor is its fault)."""
        stale = sorted(s.value for s in self.stale)
        publishers = {name: self.count_publishers(name) for name in self.sensor_topics.values()}
        shared = [f"{n} publishers on {name}" for name, n in publishers.items() if n > 1]
        return Report(values={
            **{f"{name} publishers": str(n) for name, n in publishers.items()},
            **{f"{stream}_publisher_handovers": str(gate.handovers)
               for stream, gate in self.publisher_gates.items()},
            "fusion_mode": self.config.fusion_mode, "stale_sensors": ",".join(stale),
            "encoder_resets": str(self.observer.encoder_resets),
            "gyro_bias_rad_s": f"{self.observer.gyro_bias_rad_s:.6f}",
        }, fault=f"stale: {', '.join(stale)}" if stale else "",
            warning=("; ".join(shared) + " (only the first one's samples are used)"
                     if shared else ""))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``fusion_observer``."""
    return run_node(FusionObserverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
