"""arm_controller: Prop. 1 (eq 6) drives each 3-joint arm to a Cartesian target.

Subscribes /arm_target (PointStamped; ``header.frame_id`` names the arm, ``left_arm`` or
``right_arm``: the shoulder frame, x forward, z up, so the arm's plane is x-z and
``point.y`` must be 0). On a new target, the Prop. 1 law is iterated from the measured
joint angles (``arm_kinematics.solve_arm_target``, through the gear trains of Def. 1)
to the joint angles that put the hand on the target; the node then publishes /arm_cmd
(JointState positions) at ``rate_hz``, moving every joint towards them at the arm's
joint speed limit (``joint_step_towards``), until /sim/joint_states shows the arm there.

A target out of reach, off the arm's plane, non-finite, or for an unknown arm is
rejected with a logged reason and the previous target is kept. /sim/joint_states
(250 Hz) is subscribed only while an arm is moving.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState

from omni_humanoid_control.core.arm_kinematics import (
    UnreachableTargetError,
    forward_kinematics,
    joint_from_motor,
    joint_step_towards,
    motor_from_joint,
    solve_arm_target,
)
from omni_humanoid_control.core.robot_config import load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import joint_values
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import ParamSpec, declare_params
from omni_humanoid_ros.qos import profile_for

PARAMS = (
    ParamSpec("robot_config", "", "Path of robot.yaml; empty for the installed one."),
    ParamSpec("rate_hz", 50.0, "Command rate of /arm_cmd (sim time).", 1.0, 500.0),
    ParamSpec("gain", 0.5, "Prop. 1 step fraction per iteration, in (0, 1].", 0.01, 1.0),
    ParamSpec("damping_m", 0.01, "Damped least-squares lambda (m).", 1e-5, 1.0),
    ParamSpec("plane_tolerance_m", 0.001,
              "Largest accepted |point.y|: the arm moves in its x-z plane only.", 0.0, 0.1),
    ParamSpec("arrived_rad", 0.002,
              "An arm has arrived when every joint is this close to its goal.", 1e-5, 0.5),
)


class ArmControllerNode(Node):
    """Thin wrapper of the arm_kinematics core."""

    def __init__(self) -> None:
        super().__init__("arm_controller")
        self.params = declare_params(self, PARAMS)
        self.arm = load_robot_config(self.params["robot_config"] or None).arms
        self.goals: dict[str, np.ndarray] = {}  # arm -> joint angles theta (3,) to reach
        self.measured: dict[str, np.ndarray] = {}
        self._joints_sub: Subscription | None = None
        self._last_tick_s: float | None = None
        self.pub = self.create_publisher(
            JointState, topics.ARM_CMD.name, profile_for(topics.ARM_CMD.qos))
        self.create_subscription(PointStamped, topics.ARM_TARGET.name, self._on_target,
                                 profile_for(topics.ARM_TARGET.qos))
        self.create_timer(1.0 / self.params["rate_hz"], self._on_timer)

    def _on_target(self, msg: PointStamped) -> None:
        arm = msg.header.frame_id
        x, y, z = msg.point.x, msg.point.y, msg.point.z
        reason = None
        if arm not in self.arm.names:
            reason = f"unknown arm frame {arm!r}; expected one of {list(self.arm.names)}"
        elif not all(math.isfinite(v) for v in (x, y, z)):
            reason = f"non-finite target ({x}, {y}, {z})"
        elif abs(y) > self.params["plane_tolerance_m"]:
            reason = f"target y={y:.4f} m is off the arm's x-z plane"
        else:
            theta = self.measured.get(arm, np.zeros(3))
            try:
                phi = solve_arm_target((x, z), motor_from_joint(theta, self.arm.gear_ratios),
                                       self.arm, gain=self.params["gain"],
                                       damping_m=self.params["damping_m"])
            except UnreachableTargetError as exc:
                reason = str(exc)
        if reason is not None:
            self.get_logger().error(f"/arm_target rejected: {reason}")
            return
        self.goals[arm] = joint_from_motor(phi, self.arm.gear_ratios)
        if self._joints_sub is None:
            self._joints_sub = self.create_subscription(
                JointState, topics.SIM_JOINT_STATES.name, self._on_joints,
                profile_for(topics.SIM_JOINT_STATES.qos))
        self.get_logger().info(
            f"{arm} target ({x:.3f}, {z:.3f}) m accepted: joints "
            f"{np.round(self.goals[arm], 3).tolist()} rad")

    def _on_joints(self, msg: JointState) -> None:
        for arm in self.arm.names:
            try:
                self.measured[arm] = joint_values(msg, self.arm.joint_names(arm))
            except ValueError:
                continue

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        last, self._last_tick_s = self._last_tick_s, now
        if last is None or now <= last:
            return
        max_step = self.arm.max_joint_speed_rad_s * (now - last)
        names: list[str] = []
        positions: list[float] = []
        for arm, goal in list(self.goals.items()):
            theta = self.measured.get(arm)
            if theta is None:
                continue
            if np.max(np.abs(goal - theta)) <= self.params["arrived_rad"]:
                hand = forward_kinematics(theta, self.arm.link_lengths_m)
                self.get_logger().info(
                    f"{arm} arrived: hand at ({hand[0]:.4f}, {hand[1]:.4f}) m")
                del self.goals[arm]
                continue
            names += self.arm.joint_names(arm)
            positions += [float(v) for v in joint_step_towards(theta, goal, max_step)]
        if names:
            msg = JointState(name=names, position=positions)
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(msg)
        if not self.goals and self._joints_sub is not None:
            self.destroy_subscription(self._joints_sub)
            self._joints_sub = None


def main(args: list[str] | None = None) -> int:
    """Entry point of ``arm_controller``."""
    return run_node(ArmControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
