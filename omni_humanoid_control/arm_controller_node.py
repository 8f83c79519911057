"""arm_controller: Prop. 1 (eq 6) drives each 3-joint arm to a Cartesian target.

Subscribes /arm_target (PointStamped; ``header.frame_id`` names the arm, ``left_arm`` or
``right_arm``: the shoulder frame, x forward, z up, so the arm's plane is x-z and
``point.y`` must be 0). On a new target, the Prop. 1 law is iterated from the measured
joint angles (``arm_motion.solve_arm_target``, through the gear trains of Def. 1) to the
joint angles that put the hand on the target; the node then publishes /arm_cmd
(JointState positions) at ``rate_hz``, moving every joint towards them at the arm's
joint speed limit, until /sim/joint_states shows the arm there. The math is
``arm_motion.ArmMotion``.

A target out of reach, off the arm's plane, non-finite, or for an unknown arm is
rejected with a logged reason and the previous target is kept. /sim/joint_states
(250 Hz) is subscribed only while an arm is moving.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState

from omni_humanoid_control.core.arm_motion import ArmMotion, ArmTargetRejectedError
from omni_humanoid_control.core.checks import FloatArray
from omni_humanoid_control.core.robot_config import load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import joint_values
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import RobotConfigParam, param
from omni_humanoid_ros.qos import profile_for


@dataclass(frozen=True, kw_only=True)
class ArmControllerConfig(RobotConfigParam):
    """arm_controller's parameters (config/arm.yaml)."""

    rate_hz: float = param(50.0, "Command rate of /arm_cmd (sim time).", 1.0, 500.0)
    gain: float = param(0.5, "Prop. 1 step fraction per iteration, in (0, 1].", 0.01, 1.0)
    damping_m: float = param(0.01, "Damped least-squares lambda (m).", 1e-5, 1.0)
    plane_tolerance_m: float = param(
        0.001, "Largest accepted |point.y|: the arm moves in its x-z plane only.", 0.0, 0.1)
    arrived_rad: float = param(
        0.002, "An arm has arrived when every joint is this close to its goal.", 1e-5, 0.5)


class ArmControllerNode(Node):
    """Thin wrapper of :class:`arm_motion.ArmMotion`."""

    def __init__(self) -> None:
        super().__init__("arm_controller")
        self.config = config = ArmControllerConfig.declare(self)
        arm = load_robot_config(config.robot_config or None).arms
        self.motion = ArmMotion(arm, gain=config.gain, damping_m=config.damping_m,
                                plane_tolerance_m=config.plane_tolerance_m,
                                arrived_rad=config.arrived_rad)
        self.measured: dict[str, FloatArray] = {}
        self._joints_sub: Subscription | None = None
        self._last_tick_s: float | None = None
        self.pub = self.create_publisher(
            JointState, topics.ARM_CMD.name, profile_for(topics.ARM_CMD.qos))
        self.create_subscription(PointStamped, topics.ARM_TARGET.name, self._on_target,
                                 profile_for(topics.ARM_TARGET.qos))
        self.create_timer(1.0 / config.rate_hz, self._on_timer)

    def _on_target(self, msg: PointStamped) -> None:
        arm, p = msg.header.frame_id, msg.point
        try:
            goal = self.motion.set_target(arm, (p.x, p.y, p.z), self.measured.get(arm))
        except ArmTargetRejectedError as exc:
            self.get_logger().error(f"/arm_target rejected: {exc}")
            return
        if self._joints_sub is None:
            self._joints_sub = self.create_subscription(
                JointState, topics.SIM_JOINT_STATES.name, self._on_joints,
                profile_for(topics.SIM_JOINT_STATES.qos))
        self.get_logger().info(
            f"{arm} target ({p.x:.3f}, {p.z:.3f}) m accepted: joints "
            f"{np.round(goal, 3).tolist()} rad")

    def _on_joints(self, msg: JointState) -> None:
        for arm in self.motion.arm.names:
            try:
                self.measured[arm] = joint_values(msg, self.motion.arm.joint_names(arm))
            except ValueError:
                continue

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        last, self._last_tick_s = self._last_tick_s, now
        if last is None or now <= last:
            return
        command = self.motion.step(self.measured, now - last)
        for arm, (x, z) in command.arrived:
            self.get_logger().info(f"{arm} arrived: hand at ({x:.4f}, {z:.4f}) m")
        if command.joint_names:
            msg = JointState(name=list(command.joint_names),
                             position=list(command.positions_rad))
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(msg)
        if not self.motion.moving and self._joints_sub is not None:
            self.destroy_subscription(self._joints_sub)
            self._joints_sub = None


def main(args: list[str] | None = None) -> int:
    """Entry point of ``arm_controller``."""
    return run_node(ArmControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
