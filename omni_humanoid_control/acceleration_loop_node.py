"""acceleration_loop: Prop. 7 (eqs 44-45), feedback 3 and step 5: the fastest loop.

Subscribes /cascade/accel_ref (from velocity_loop), /observer/accel and /observer/odom;
publishes /cascade/accel_cmd (AccelStamped in odom: u''_{t+1} of step 4) and /wheel_cmd
(JointState velocity: Phi'_{t+1} of step 5, rad/s). When an input is stale the wheels
are commanded to zero and the loop state is reset. The math is
``cascade.AccelerationLoop``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from omni_humanoid_control.core.cascade import ACCELERATION_CONVERGED, AccelerationLoop
from omni_humanoid_control.core.checks import FloatArray
from omni_humanoid_control.loop_node import LoopConfig, LoopNode
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import (
    accel_stamped,
    accel_vector,
    odometry_pose,
    odometry_world_velocity,
)
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import param
from omni_humanoid_ros.qos import profile_for

#: Which of (x, y, yaw) /observer/accel measures: the IMU's accelerometer gives no yaw
#: acceleration, so the loop takes its own previous command there (cascade.AccelerationLoop).
MEASURED_AXES = (True, True, False)


@dataclass(frozen=True, kw_only=True)
class AccelerationLoopConfig(LoopConfig):
    """acceleration_loop's parameters (its own and the shared loop ones)."""

    accel_gain: float = param(
        0.05, "Relaxation of step 3's successive approximation (eq 44); 1 is literal. "
        "Low, because the accelerometer feedback carries the rollers' vibration.",
        0.001, 1.0)

    @property
    def loop_rate_hz(self) -> float:
        """The acceleration loop's rate."""
        return self.acceleration_rate_hz


class AccelerationLoopNode(LoopNode[AccelerationLoopConfig]):
    """Thin wrapper of :class:`cascade.AccelerationLoop`."""

    def __init__(self) -> None:
        super().__init__("acceleration_loop", AccelerationLoopConfig,
                         ("accel_ref", "accel", "odom"),
                         producer_rate_params={"accel_ref": "velocity_rate_hz"})
        self.loop = AccelerationLoop(self.kinematics, self.limits, self.config.accel_gain,
                                     measured_axes=MEASURED_AXES)
        self.wheel_names = list(self.robot.base.wheel_names)
        self.accel_ref = np.zeros(3)
        self.accel_hat = np.zeros(3)
        self.velocity_hat = np.zeros(3)
        self.yaw_hat = 0.0
        self.was_stale = True
        self.cmd_pub = self.create_publisher(
            JointState, topics.WHEEL_CMD.name, profile_for(topics.WHEEL_CMD.qos))
        self.acc_pub = self.create_publisher(
            AccelStamped, topics.ACCEL_CMD.name, profile_for(topics.ACCEL_CMD.qos))
        self.create_subscription(AccelStamped, topics.ACCEL_REF.name, self._on_accel_ref,
                                 profile_for(topics.ACCEL_REF.qos))
        self.create_subscription(AccelStamped, topics.OBSERVER_ACCEL.name, self._on_accel,
                                 profile_for(topics.OBSERVER_ACCEL.qos))
        self.create_subscription(Odometry, topics.OBSERVER_ODOM.name, self._on_odom,
                                 profile_for(topics.OBSERVER_ODOM.qos))

    def _on_accel_ref(self, msg: AccelStamped) -> None:
        value = accel_vector(msg)
        if np.all(np.isfinite(value)):
            self.accel_ref = value
            self.mark_input("accel_ref")

    def _on_accel(self, msg: AccelStamped) -> None:
        value = accel_vector(msg)
        if np.all(np.isfinite(value)):
            self.accel_hat = value
            self.mark_input("accel")

    def _on_odom(self, msg: Odometry) -> None:
        pose, velocity = odometry_pose(msg), odometry_world_velocity(msg)
        if np.all(np.isfinite(pose)) and np.all(np.isfinite(velocity)):
            self.yaw_hat, self.velocity_hat = float(pose[2]), velocity
            self.mark_input("odom")

    def step(self, now_s: float, dt_s: float) -> None:
        if self.was_stale:
            # Resume from the observed motion rather than from a stale integrator.
            self.loop.reset(self.velocity_hat)
            self.was_stale = False
        wheel_cmd, accel_cmd = self.loop.update(self.accel_ref, self.accel_hat, self.yaw_hat, dt_s)
        self.converged = ACCELERATION_CONVERGED.converged(self.accel_ref, accel_cmd)
        self._publish(wheel_cmd, accel_cmd)

    def on_stale(self, now_s: float) -> None:
        self.was_stale = True
        self.loop.reset()
        self._publish(np.zeros(4), np.zeros(3))

    def _publish(self, wheel_cmd: FloatArray, accel_cmd: FloatArray) -> None:
        stamp = self.get_clock().now().to_msg()
        cmd = JointState()
        cmd.header.stamp = stamp
        cmd.name = self.wheel_names
        cmd.velocity = [float(v) for v in wheel_cmd]
        self.cmd_pub.publish(cmd)
        self.acc_pub.publish(accel_stamped(stamp, "odom", accel_cmd))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``acceleration_loop``."""
    return run_node(AccelerationLoopNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
