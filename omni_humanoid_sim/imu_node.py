"""imu: gyro, accelerometer and absolute-yaw ("inclinometer") model on the ground truth.

Subscribes /sim/ground_truth (the plant publishes it at 250 Hz, so the IMU can run at
250 Hz without a topic of its own) and publishes /imu (sensor_msgs/Imu, frame
``base_link``), stamped with the truth sample's sim time and decimated to ``rate_hz``:

* angular_velocity: true body rate + white noise, plus the constant bias on z;
* linear_acceleration: specific force in base_link, +g on z for a level robot at rest
  (REP-145), the truth's ``delta v / delta t`` over the sample interval, plus white noise;
* orientation: the quaternion of the absolute yaw (docs/equations.md erratum 11) + noise;
  roll and pitch are not measured (0, variance :data:`UNMEASURED_VARIANCE`).

Covariances are diagonal from the configured noise (at least :data:`VARIANCE_FLOOR`, since
an all-zero matrix means "unknown" in sensor_msgs/Imu). Defaults are the "default sensor
noise" of config/sensors.yaml; ``noise_free:=true`` zeroes every noise and the bias.
/diagnostics (every second of wall time): samples published, the input's silence and
rejected inputs.
"""

from __future__ import annotations

from omni_humanoid_core.ticks import NS_PER_S
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import BODY_FRAME
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report, Silence
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_sim.config import ImuConfig
from omni_humanoid_sim.sensor_models import (
    IMU_STREAM,
    ImuModel,
    ImuSample,
    SampleDecimator,
    make_rng,
)

#: Reported variance of the unmeasured roll and pitch (rad^2): effectively unknown.
UNMEASURED_VARIANCE = 1e6
#: Smallest reported variance, so a noise-free IMU does not read as "covariance unknown".
VARIANCE_FLOOR = 1e-12


class ImuNode(LeanNode):
    """Thin wrapper of :class:`ImuModel`."""

    def __init__(self) -> None:
        super().__init__("imu")
        self.drop_clock()  # every output carries its input's stamp
        self.config = declare_config(ImuConfig, self)
        self.lockstep = self.config.lockstep
        self.model = ImuModel(self.config.noise, make_rng(self.config.seed, IMU_STREAM),
                              self.config.gravity)
        self.decimator = SampleDecimator(self.config.rate_hz)
        n = self.config.noise
        self.variances = (
            max(n.gyro_noise_std_rad_s**2, VARIANCE_FLOOR),
            max(n.accel_noise_std_m_s2**2, VARIANCE_FLOOR),
            max(n.yaw_noise_std_rad**2, VARIANCE_FLOOR),
        )
        self.pub = self.publisher(topics.IMU)
        self.subscribe(topics.GROUND_TRUTH, self._on_truth, raw=True)
        self.published = 0
        self.last_stamp_ns = 0
        self.diagnostics = DiagnosticsReporter(
            self, lambda: Report({"published": str(self.published)}),
            inputs=[Silence.of_topic(topics.GROUND_TRUTH.name)],
            stamp_ns=lambda: self.last_stamp_ns)
        self.get_logger().info(f"imu: {self.config.rate_hz} Hz, {n}")

    def _on_truth(self, data: bytes) -> None:
        # Every truth sample feeds the model (the accelerometer differences velocities);
        # only the due ones are published.
        name = topics.GROUND_TRUTH.name
        self.diagnostics.received(name)
        try:
            truth = cdr.decode_odometry(data)
        except ValueError as exc:
            self.diagnostics.count(name, "malformed")
            self.get_logger().warning(f"bad {name}: {exc}", throttle_duration_sec=1.0)
            return
        t = truth.stamp_ns / NS_PER_S
        pose, twist = truth.pose, truth.twist
        sample = self.model.measure(t, pose[3:], twist[:3], twist[3:])
        if sample is not None and self.decimator.due(t):
            self.pub.publish(self._imu_bytes(sample, truth.stamp_ns))
            self.last_stamp_ns = truth.stamp_ns
            self.published += 1

    def _imu_bytes(self, sample: ImuSample, stamp_ns: int) -> bytes:
        gyro_var, accel_var, yaw_var = self.variances
        # Row-major 3x3 about x, y, z.
        return cdr.encode_imu(cdr.ImuData(
            stamp_ns, BODY_FRAME, tuple(sample.orientation_xyzw.tolist()),
            _diagonal(UNMEASURED_VARIANCE, UNMEASURED_VARIANCE, yaw_var),
            tuple(sample.angular_velocity_rad_s.tolist()), _diagonal(gyro_var, gyro_var, gyro_var),
            tuple(sample.linear_acceleration_m_s2.tolist()),
            _diagonal(accel_var, accel_var, accel_var)))


def _diagonal(x: float, y: float, z: float) -> tuple[float, ...]:
    return (x, 0.0, 0.0, 0.0, y, 0.0, 0.0, 0.0, z)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``imu``."""
    return run_node(ImuNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
