"""The goal topics (docs/design.md#goals), shared by position_loop and pid_baseline.

* ``/goal_point`` (PointStamped) appends a goal; ``/goal_path`` (Path, transient local)
  replaces the queue, and an empty path cancels it and stops the robot.
* ``/goal_pose`` (PoseStamped) replaces the queue by one goal with a heading.
* ``/goal_reached`` (PointStamped) is published once per goal reached.
* NaN/inf coordinates, a frame other than ``odom``, points outside the workspace and
  (``/goal_pose``) a quaternion that is not finite or not normalised are rejected with
  a logged reason, counted on /diagnostics as ``<topic> <reason>``; the queue stays as
  it was. While ``busy`` says so (a velocity command drives the base) every goal is
  rejected as ``cmd_vel_active``.

The rules are ``core.goal_driver.GoalDriver``'s (and ``core.goals``'); this module wires
them to the topics.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node

from omni_humanoid_core.goal_driver import GoalDriver, GoalStep
from omni_humanoid_core.goals import GoalRejectedError
from omni_humanoid_ros import topics
from omni_humanoid_ros.diagnostics import DiagnosticsReporter
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.runtime import LeanNode


class GoalInterface:
    """The goal topics of one node, wired to its :class:`GoalDriver`.

    Args:
        node: the node that subscribes and publishes.
        driver: the driver whose goals the topics set.
        on_route_change: called after a /goal_path or /goal_pose replaced the route.
        diagnostics: where rejected goals are counted (None: only logged).
        busy: returns True while goals are not accepted (a velocity command drives).
    """

    def __init__(self, node: Node, driver: GoalDriver,
                 on_route_change: Callable[[], None] | None = None,
                 diagnostics: DiagnosticsReporter | None = None,
                 busy: Callable[[], bool] | None = None) -> None:
        self._node = node
        self._driver = driver
        self._on_route_change = on_route_change
        self._diagnostics = diagnostics
        self._busy = busy
        self._reached_pub = node.create_publisher(
            PointStamped, topics.GOAL_REACHED.name, profile_for(topics.GOAL_REACHED.qos))
        if isinstance(node, LeanNode):
            node.counted(self._reached_pub)
        node.create_subscription(PointStamped, topics.GOAL_POINT.name, self._on_point,
                                 profile_for(topics.GOAL_POINT.qos))
        node.create_subscription(Path, topics.GOAL_PATH.name, self._on_path,
                                 profile_for(topics.GOAL_PATH.qos))
        node.create_subscription(PoseStamped, topics.GOAL_POSE.name, self._on_pose,
                                 profile_for(topics.GOAL_POSE.qos))

    def announce(self, step: GoalStep, stamp: Time) -> None:
        """Log a heading taken at ``step``, and publish its reached goal on /goal_reached
        stamped ``stamp`` (the tick's time)."""
        if step.heading_taken:
            self._node.get_logger().info(
                f"holding heading {math.degrees(step.heading_rad):.2f} deg")
        goal = step.reached
        if goal is None:
            return
        msg = PointStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = "odom"
        msg.point.x, msg.point.y = goal.x, goal.y
        self._reached_pub.publish(msg)
        self._node.get_logger().info(
            f"goal ({goal.x:.3f}, {goal.y:.3f}) reached; {self._driver.queued} left")

    def _reject(self, topic: str, exc: GoalRejectedError, what: str = "rejected") -> None:
        if self._diagnostics is not None:
            self._diagnostics.count(topic, exc.reason)
        self._node.get_logger().error(f"{topic} {what}: {exc}")

    def _check_free(self) -> None:
        if self._busy is not None and self._busy():
            raise GoalRejectedError("a velocity command drives the base; goals are "
                                    "accepted once it has timed out", "cmd_vel_active")

    def _on_point(self, msg: PointStamped) -> None:
        try:
            self._check_free()
            goal = self._driver.append(msg.point.x, msg.point.y, msg.header.frame_id)
        except GoalRejectedError as exc:
            self._reject(topics.GOAL_POINT.name, exc)
            return
        self._node.get_logger().info(
            f"goal ({goal.x:.3f}, {goal.y:.3f}) queued; {self._driver.queued} in queue")

    def _on_path(self, msg: Path) -> None:
        points = [
            (p.pose.position.x, p.pose.position.y, p.header.frame_id or msg.header.frame_id)
            for p in msg.poses
        ]
        try:
            self._check_free()
            goals = self._driver.replace(points)
        except GoalRejectedError as exc:
            self._reject(topics.GOAL_PATH.name, exc, "rejected, queue unchanged")
            return
        if not goals:
            self._node.get_logger().info("empty /goal_path: goals cancelled, stopping")
        else:
            self._node.get_logger().info(f"/goal_path: queue replaced by {len(goals)} goals")
        if self._on_route_change is not None:
            self._on_route_change()

    def _on_pose(self, msg: PoseStamped) -> None:
        position, q = msg.pose.position, msg.pose.orientation
        try:
            self._check_free()
            goal = self._driver.replace_with_pose(position.x, position.y,
                                                  (q.x, q.y, q.z, q.w), msg.header.frame_id)
        except GoalRejectedError as exc:
            self._reject(topics.GOAL_POSE.name, exc, "rejected, queue unchanged")
            return
        self._node.get_logger().info(
            f"/goal_pose: queue replaced by ({goal.x:.3f}, {goal.y:.3f}) at heading "
            f"{math.degrees(goal.yaw or 0.0):.2f} deg")
        if self._on_route_change is not None:
            self._on_route_change()
