"""position_loop: Prop. 5, the slowest loop. Holds the goal queue (goal_interface.py).

With no goal (at start, or after an empty /goal_path cancels the queue) it keeps station
at the pose it had then; after the last goal it holds that goal (``core.route``).

Subscribes /observer/odom (fused pose) and /encoders (wheel angles Phi_hat); publishes
/cascade/wheel_rate_ref (JointState: position = wheel-angle goal Phi_{t+1} of step 1,
velocity = wheel-rate reference dPhi_{t+1}/dt of feedback 1) for the velocity loop,
/cascade/predicted_pose (step 6, eq 34: the pose one period ahead) and /goal_reached.
The math is ``cascade.PositionLoop``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from omni_humanoid_control.core.cascade import PositionLoop
from omni_humanoid_control.core.checks import FloatArray
from omni_humanoid_control.core.route import RouteTracker, heading_warning
from omni_humanoid_control.goal_interface import GoalConfig, GoalInterface
from omni_humanoid_control.loop_node import LoopConfig, LoopNode
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import joint_values, odometry_pose, quaternion_from_yaw
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import param
from omni_humanoid_ros.qos import profile_for


@dataclass(frozen=True, kw_only=True)
class PositionLoopConfig(GoalConfig, LoopConfig):
    """position_loop's parameters (its own, the goal ones and the shared loop ones)."""

    horizon_s: float = param(
        0.8, "tau_position: feedback 1 asks to close the pose error over this time.",
        0.05, 10.0)
    decel_fraction: float = param(
        0.7, "Share of max_acceleration the approach profile brakes with.", 0.05, 1.0)
    cross_track_horizon_s: float = param(
        0.3, "Close the error across the straight segment over this time (0: off, the "
        "paper's plain goal error).", 0.0, 10.0)
    hold_initial_heading: bool = param(
        True, "Hold the first observed yaw as the heading reference (else heading_ref_rad).")
    heading_ref_rad: float = param(
        0.0, "Heading reference when not holding the initial one.", -math.pi, math.pi,
        in_file=False)

    def __post_init__(self) -> None:
        LoopConfig.__post_init__(self)
        GoalConfig.__post_init__(self)

    @property
    def loop_rate_hz(self) -> float:
        """The position loop's rate."""
        return self.position_rate_hz


class PositionLoopNode(LoopNode[PositionLoopConfig]):
    """Thin wrapper of :class:`cascade.PositionLoop` and :class:`route.RouteTracker`."""

    def __init__(self) -> None:
        super().__init__("position_loop", PositionLoopConfig, ("odom", "encoders"))
        config = self.config
        self.loop = PositionLoop(self.kinematics, self.limits, config.horizon_s,
                                 config.decel_fraction, config.cross_track_horizon_s or None)
        self.goals = GoalInterface(
            self, config, None if config.hold_initial_heading else config.heading_ref_rad)
        self.route = RouteTracker()
        self.wheel_names = list(self.robot.base.wheel_names)
        self.wheel_angles: FloatArray | None = None
        self.pub = self.create_publisher(
            JointState, topics.WHEEL_RATE_REF.name, profile_for(topics.WHEEL_RATE_REF.qos))
        self.prediction_pub = self.create_publisher(
            PoseStamped, topics.PREDICTED_POSE.name, profile_for(topics.PREDICTED_POSE.qos))
        self.create_subscription(Odometry, topics.OBSERVER_ODOM.name, self._on_odom,
                                 profile_for(topics.OBSERVER_ODOM.qos))
        self.create_subscription(JointState, topics.ENCODERS.name, self._on_encoders,
                                 profile_for(topics.ENCODERS.qos))

    def _on_odom(self, msg: Odometry) -> None:
        if self.goals.observe_pose(odometry_pose(msg)):
            self.mark_input("odom")

    def _on_encoders(self, msg: JointState) -> None:
        try:
            self.wheel_angles = joint_values(msg, self.wheel_names)
        except ValueError as exc:
            self.get_logger().warning(f"/encoders ignored: {exc}", throttle_duration_sec=1.0)
            return
        self.mark_input("encoders")

    def step(self, now_s: float, dt_s: float) -> None:
        pose, heading_ref = self.goals.pose, self.goals.heading_ref
        assert pose is not None and heading_ref is not None and self.wheel_angles is not None
        self.goals.check_reached(pose[:2])
        drive = self.route.update(self.goals.target(), pose[:2])
        goal = np.array([drive.goal_xy[0], drive.goal_xy[1], heading_ref])
        out = self.loop.update(goal, pose, self.wheel_angles, dt_s, drive.segment_start)
        self.converged = not self.goals.active
        warning = heading_warning(float(out.error_world[2]))
        if warning is not None:
            self.get_logger().warning(warning, throttle_duration_sec=1.0)
        self._publish(out.wheel_angle_goal, out.wheel_rate_ref)
        prediction = PoseStamped()
        prediction.header.stamp = self.get_clock().now().to_msg()
        prediction.header.frame_id = "odom"
        prediction.pose.position.x, prediction.pose.position.y = out.predicted_pose[:2]
        prediction.pose.orientation = quaternion_from_yaw(float(out.predicted_pose[2]))
        self.prediction_pub.publish(prediction)

    def on_stale(self, now_s: float) -> None:
        angles = self.wheel_angles if self.wheel_angles is not None else np.zeros(4)
        self._publish(angles, np.zeros(4))

    def _publish(self, angle_goal: FloatArray, rate_ref: FloatArray) -> None:
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = self.wheel_names
        msg.position = [float(v) for v in angle_goal]
        msg.velocity = [float(v) for v in rate_ref]
        self.pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``position_loop``."""
    return run_node(PositionLoopNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
