"""The goal topics (docs/design.md#goals), shared by position_loop and pid_baseline.

* ``/goal_point`` (PointStamped) appends a goal; ``/goal_path`` (Path, transient local)
  replaces the queue, and an empty path cancels it and stops the robot.
* ``/goal_reached`` (PointStamped) is published once per goal reached.
* NaN/inf coordinates, a frame other than ``odom`` and points outside the workspace are
  rejected with a logged reason; the queue stays as it was.

The rules are ``core.goals.GoalFollower``'s; this module wires them to the topics.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Path
from rclpy.node import Node

from omni_humanoid_control.config import GoalConfig
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.goals import Goal, GoalFollower, GoalRejectedError
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.reference import (
    ReferenceGenerator,
    ReferenceState,
    waypoint_velocity,
)
from omni_humanoid_ros import topics
from omni_humanoid_ros.qos import profile_for


class GoalInterface:
    """Subscriptions, the goal follower and /goal_reached for one node, and the pose it drives.

    The heading it holds is ``config.heading_ref_rad``, or with ``hold_initial_heading``
    the yaw of the first pose seen.

    Args:
        on_route_change: called after a /goal_path replaced the route (empty or not).
        pass_waypoints: a /goal_path's points but the last are passed without stopping.
    """

    def __init__(self, node: Node, config: GoalConfig,
                 on_route_change: Callable[[], None] | None = None, *,
                 pass_waypoints: bool = False) -> None:
        self._node = node
        self._pass_waypoints = pass_waypoints
        self.heading_ref = None if config.hold_initial_heading else config.heading_ref_rad
        self._on_route_change = on_route_change
        self.follower = GoalFollower(config.goal_workspace, config.criterion)
        self._reached_pub = node.create_publisher(
            PointStamped, topics.GOAL_REACHED.name, profile_for(topics.GOAL_REACHED.qos))
        node.create_subscription(PointStamped, topics.GOAL_POINT.name, self._on_point,
                                 profile_for(topics.GOAL_POINT.qos))
        node.create_subscription(Path, topics.GOAL_PATH.name, self._on_path,
                                 profile_for(topics.GOAL_PATH.qos))

    def heading(self, pose: FloatArray) -> float:
        """The heading to hold (rad): the given one, else the yaw of the first pose seen."""
        if self.heading_ref is None:
            self.heading_ref = float(pose[2])
            self._node.get_logger().info(
                f"holding heading {math.degrees(self.heading_ref):.2f} deg")
        return self.heading_ref

    def target(self) -> Goal | None:
        """The goal to drive to: the current one, else the held last goal."""
        return self.follower.target()

    @property
    def active(self) -> bool:
        """True while a queued goal has not been reached."""
        return self.follower.queue.current is not None

    def follow_reference(self, reference: ReferenceGenerator, t_s: float, goal: FloatArray,
                         pose: FloatArray, velocity: FloatArray, heading: float,
                         limits: AxisLimits, fraction: float, lead_s: float
                         ) -> tuple[ReferenceState, FloatArray]:
        """The reference at ``t_s`` (s) for ``goal`` (re-planned as needed; a waypoint to
        pass is planned to with :func:`reference.waypoint_velocity` at ``fraction``), and
        its velocity ``lead_s`` ahead, the feed-forward."""
        now = reference.update(t_s, goal, pose, velocity, heading=heading,
                               target_velocity=self._passing_velocity(pose[:2], heading,
                                                                      limits, fraction))
        return now, reference.sample(t_s + lead_s).velocity

    def _passing_velocity(self, position_xy: FloatArray, heading: float, limits: AxisLimits,
                          fraction: float) -> FloatArray | None:
        """The velocity (3,) to pass the current goal with, if it is a waypoint to pass
        (from the last goal, else ``position_xy``)."""
        goal, after = self.follower.queue.current, self.follower.next_goal
        if goal is None or not goal.passing or after is None:
            return None
        previous = position_xy if self.follower.hold is None else (
            self.follower.hold.x, self.follower.hold.y)
        return waypoint_velocity(previous, (goal.x, goal.y), (after.x, after.y), heading,
                                 limits, fraction)

    def check_reached(self, position_xy: FloatArray, stamp: Time, *,
                      reference: ReferenceGenerator | None = None, t_s: float = 0.0
                      ) -> Goal | None:
        """Pop and announce (stamped ``stamp``, the tick's time) the current goal if
        ``position_xy`` meets the criterion. With a ``reference``, only once it has
        arrived by ``t_s`` (s) (so the next plan starts from rest at the goal), and a
        waypoint to pass once its reference has passed it."""
        if reference is not None and not reference.arrived(t_s):
            return None
        goal = self.follower.check_reached(position_xy, passed=reference is not None)
        if goal is None:
            return None
        msg = PointStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = "odom"
        msg.point.x, msg.point.y = goal.x, goal.y
        self._reached_pub.publish(msg)
        self._node.get_logger().info(
            f"goal ({goal.x:.3f}, {goal.y:.3f}) reached; {len(self.follower.queue)} left")
        return goal

    def _on_point(self, msg: PointStamped) -> None:
        try:
            goal = self.follower.queue.append(msg.point.x, msg.point.y, msg.header.frame_id)
        except GoalRejectedError as exc:
            self._node.get_logger().error(f"/goal_point rejected: {exc}")
            return
        self._node.get_logger().info(
            f"goal ({goal.x:.3f}, {goal.y:.3f}) queued; {len(self.follower.queue)} in queue")

    def _on_path(self, msg: Path) -> None:
        points = [
            (p.pose.position.x, p.pose.position.y, p.header.frame_id or msg.header.frame_id)
            for p in msg.poses
        ]
        try:
            goals = self.follower.replace(points, pass_waypoints=self._pass_waypoints)
        except GoalRejectedError as exc:
            self._node.get_logger().error(f"/goal_path rejected, queue unchanged: {exc}")
            return
        if not goals:
            self._node.get_logger().info("empty /goal_path: goals cancelled, stopping")
        else:
            self._node.get_logger().info(f"/goal_path: queue replaced by {len(goals)} goals")
        if self._on_route_change is not None:
            self._on_route_change()
