"""The harness's own ROS node: waits for the graph, sends goals, counts /goal_reached.

It runs on sim time (/clock, through the C++ events executor, so it costs little) and
stamps the goals it sends with it, so the analysis knows when each goal was sent.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Protocol

import rclpy
from geometry_msgs.msg import PointStamped
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from omni_humanoid_ros import topics
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_tools.errors import RunError


class _Processes(Protocol):
    def dead(self) -> dict[str, int]: ...


class RunMonitor:
    """A private rclpy context and node for one run."""

    def __init__(self, domain_id: int) -> None:
        self._context = rclpy.Context()
        # No rclpy signal handlers: Ctrl-C must reach the harness as KeyboardInterrupt so
        # that it stops every node before it exits.
        rclpy.init(context=self._context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("omni_humanoid_run", context=self._context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self._executor = EventsExecutor(context=self._context)
        self._executor.add_node(self.node)
        self.reached_count = 0
        self._goal_pub = self.node.create_publisher(
            PointStamped, topics.GOAL_POINT.name, profile_for(topics.GOAL_POINT.qos))
        self.node.create_subscription(
            PointStamped, topics.GOAL_REACHED.name, self._on_reached,
            profile_for(topics.GOAL_REACHED.qos))

    @property
    def sim_time_s(self) -> float:
        """The latest /clock, s (0 before the plant publishes)."""
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def _on_reached(self, msg: PointStamped) -> None:
        self.reached_count += 1

    def spin_once(self, timeout_s: float) -> None:
        """Process pending callbacks for up to ``timeout_s``."""
        self._executor.spin_once(timeout_sec=timeout_s)

    def spin_for(self, duration_s: float) -> None:
        """Process callbacks for ``duration_s`` of wall time."""
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.spin_once(0.05)

    def wait_for_graph(self, processes: _Processes, timeout_s: float,
                       check_stop: Callable[[], None] = lambda: None) -> None:
        """Block until the plant, the observer, the controller and the recorder are up.

        Up means: the plant reports sim time, the observer publishes /observer/odom, and
        two subscribers (the controller and the recorder) listen on /goal_point.

        ``check_stop`` is called on every iteration; it raises to abort the wait.

        Raises:
            RuntimeError: on timeout or when a node exits meanwhile.
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.spin_once(0.1)
            check_stop()
            dead = processes.dead()
            if dead:
                raise RunError(f"node(s) exited while starting: {dead}")
            goal_listeners = self.node.count_subscribers(topics.GOAL_POINT.name)
            observer_up = self.node.count_publishers(topics.OBSERVER_ODOM.name) >= 1
            # Discovery is per endpoint: also wait until our goal publisher has matched.
            matched = self._goal_pub.get_subscription_count() >= 2
            if self.sim_time_s > 0.0 and observer_up and goal_listeners >= 2 and matched:
                return
        raise RunError(
            f"the graph did not come up within {timeout_s:g} s (plant sim time: "
            f"{self.sim_time_s > 0.0}, observer publishing: "
            f"{self.node.count_publishers(topics.OBSERVER_ODOM.name) >= 1}, /goal_point "
            f"listeners: {self.node.count_subscribers(topics.GOAL_POINT.name)})")

    def send_goals(self, goals: Sequence[tuple[float, float]]) -> None:
        """Publish each goal on /goal_point (appends to the controller's queue)."""
        for x, y in goals:
            msg = PointStamped()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.header.frame_id = "odom"
            msg.point.x, msg.point.y = float(x), float(y)
            self._goal_pub.publish(msg)

    def close(self) -> None:
        """Destroy the node and shut the private context down."""
        self._executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self._context)
