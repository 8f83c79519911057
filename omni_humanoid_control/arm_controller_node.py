"""arm_controller: Prop. 1 (eq 6) drives each 3-joint arm to a Cartesian target.

Subscribes /arm_target (PointStamped; ``header.frame_id`` names the arm, ``left_arm`` or
``right_arm``: the shoulder frame, x forward, z up, so the arm's plane is x-z and
``point.y`` must be 0) and /sim/joint_states (measured joint angles). Publishes
/arm_cmd (JointState position targets) at ``rate_hz`` for every arm that has a target.
A target out of reach, off the arm's plane, non-finite, or for an unknown arm is
rejected with a logged reason and the previous target is kept. The math is
``arm_kinematics.arm_step`` and ``solve_arm_target``.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from omni_humanoid_control import topics
from omni_humanoid_control.arm_kinematics import (
    UnreachableTargetError,
    arm_step,
    motor_from_joint,
    solve_arm_target,
)
from omni_humanoid_control.conversions import joint_values
from omni_humanoid_control.node_main import run_node
from omni_humanoid_control.node_params import ParamSpec, declare_params
from omni_humanoid_control.qos_profiles import profile_for
from omni_humanoid_control.robot_config import load_robot_config

PARAMS = (
    ParamSpec("robot_config", "", "Path of robot.yaml; empty for the installed one."),
    ParamSpec("rate_hz", 50.0, "Command rate of /arm_cmd.", 1.0, 500.0),
    ParamSpec("gain", 0.5, "Prop. 1 step fraction per tick, in (0, 1].", 0.01, 1.0),
    ParamSpec("damping_m", 0.01, "Damped least-squares lambda (m).", 1e-5, 1.0),
    ParamSpec("plane_tolerance_m", 0.001,
              "Largest accepted |point.y|: the arm moves in its x-z plane only.", 0.0, 0.1),
)


class ArmControllerNode(Node):
    """Thin wrapper of the arm_kinematics core."""

    def __init__(self) -> None:
        super().__init__("arm_controller")
        self.params = declare_params(self, PARAMS)
        self.arm = load_robot_config(self.params["robot_config"] or None).arms
        self.targets: dict[str, np.ndarray] = {}
        self.measured: dict[str, np.ndarray] = {}
        self.pub = self.create_publisher(
            JointState, topics.ARM_CMD.name, profile_for(topics.ARM_CMD.qos))
        self.create_subscription(PointStamped, topics.ARM_TARGET.name, self._on_target,
                                 profile_for(topics.ARM_TARGET.qos))
        self.create_subscription(JointState, topics.SIM_JOINT_STATES.name, self._on_joints,
                                 profile_for(topics.SIM_JOINT_STATES.qos))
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
            try:
                theta = self.measured.get(arm, np.zeros(3))
                solve_arm_target((x, z), motor_from_joint(theta, self.arm.gear_ratios), self.arm)
            except UnreachableTargetError as exc:
                reason = str(exc)
        if reason is not None:
            self.get_logger().error(f"/arm_target rejected: {reason}")
            return
        self.targets[arm] = np.array([x, z])
        self.get_logger().info(f"{arm} target ({x:.3f}, {z:.3f}) m accepted")

    def _on_joints(self, msg: JointState) -> None:
        for arm in self.arm.names:
            try:
                self.measured[arm] = joint_values(msg, self.arm.joint_names(arm))
            except ValueError:
                continue

    def _on_timer(self) -> None:
        dt = 1.0 / self.params["rate_hz"]
        names: list[str] = []
        positions: list[float] = []
        for arm, target in self.targets.items():
            theta = self.measured.get(arm)
            if theta is None:
                continue
            command = arm_step(theta, target, dt, self.arm, gain=self.params["gain"],
                               damping_m=self.params["damping_m"])
            names += self.arm.joint_names(arm)
            positions += [float(v) for v in command]
        if names:
            msg = JointState(name=names, position=positions)
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``arm_controller``."""
    return run_node(ArmControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
