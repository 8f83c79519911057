"""velocity_loop: Prop. 6 step 2 (eq 39) and Table 1 feedback 2, the middle-rate loop.

Subscribes /cascade/wheel_rate_ref (from position_loop) and /observer/odom; publishes
/cascade/velocity_ref (TwistStamped in odom: u'_{t+1}) and /cascade/accel_ref
(AccelStamped in odom: u''_{t+1}) for the acceleration loop. The math is
``cascade.VelocityLoop``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import AccelStamped, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from omni_humanoid_control.core.cascade import VELOCITY_CONVERGED, VelocityLoop
from omni_humanoid_control.core.checks import FloatArray
from omni_humanoid_control.loop_node import LoopConfig, LoopNode
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import (
    accel_stamped,
    joint_values,
    odometry_pose,
    odometry_world_velocity,
    twist_stamped,
)
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import param
from omni_humanoid_ros.qos import profile_for


@dataclass(frozen=True, kw_only=True)
class VelocityLoopConfig(LoopConfig):
    """velocity_loop's parameters (its own and the shared loop ones)."""

    horizon_s: float = param(
        0.15, "tau_velocity: feedback 2 asks to close the velocity error over this time.",
        0.005, 5.0)

    @property
    def loop_rate_hz(self) -> float:
        """The velocity loop's rate."""
        return self.velocity_rate_hz


class VelocityLoopNode(LoopNode[VelocityLoopConfig]):
    """Thin wrapper of :class:`cascade.VelocityLoop`."""

    def __init__(self) -> None:
        super().__init__("velocity_loop", VelocityLoopConfig, ("wheel_rate_ref", "odom"),
                         producer_rate_params={"wheel_rate_ref": "position_rate_hz"})
        self.loop = VelocityLoop(self.kinematics, self.limits, self.config.horizon_s)
        self.wheel_names = list(self.robot.base.wheel_names)
        self.rate_ref = np.zeros(4)
        self.velocity_hat = np.zeros(3)
        self.yaw_hat = 0.0
        self.vel_pub = self.create_publisher(
            TwistStamped, topics.VELOCITY_REF.name, profile_for(topics.VELOCITY_REF.qos))
        self.acc_pub = self.create_publisher(
            AccelStamped, topics.ACCEL_REF.name, profile_for(topics.ACCEL_REF.qos))
        self.create_subscription(JointState, topics.WHEEL_RATE_REF.name, self._on_rate_ref,
                                 profile_for(topics.WHEEL_RATE_REF.qos))
        self.create_subscription(Odometry, topics.OBSERVER_ODOM.name, self._on_odom,
                                 profile_for(topics.OBSERVER_ODOM.qos))

    def _on_rate_ref(self, msg: JointState) -> None:
        try:
            self.rate_ref = joint_values(msg, self.wheel_names, "velocity")
        except ValueError as exc:
            self.get_logger().warning(f"wheel_rate_ref ignored: {exc}", throttle_duration_sec=1.0)
            return
        self.mark_input("wheel_rate_ref")

    def _on_odom(self, msg: Odometry) -> None:
        velocity, pose = odometry_world_velocity(msg), odometry_pose(msg)
        if not (np.all(np.isfinite(velocity)) and np.all(np.isfinite(pose))):
            return
        self.velocity_hat, self.yaw_hat = velocity, float(pose[2])
        self.mark_input("odom")

    def step(self, now_s: float, dt_s: float) -> None:
        velocity_ref, accel_ref = self.loop.update(self.rate_ref, self.velocity_hat, self.yaw_hat)
        self.converged = VELOCITY_CONVERGED.converged(velocity_ref, self.velocity_hat)
        self._publish(velocity_ref, accel_ref)

    def on_stale(self, now_s: float) -> None:
        # Stop: a zero velocity reference, braking within the acceleration limits.
        _, accel_ref = self.loop.update(
            self.kinematics.inverse(np.zeros(3)), self.velocity_hat, self.yaw_hat)
        self._publish(np.zeros(3), accel_ref)

    def _publish(self, velocity_ref: FloatArray, accel_ref: FloatArray) -> None:
        stamp = self.get_clock().now().to_msg()
        self.vel_pub.publish(twist_stamped(stamp, "odom", velocity_ref))
        self.acc_pub.publish(accel_stamped(stamp, "odom", accel_ref))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``velocity_loop``."""
    return run_node(VelocityLoopNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
