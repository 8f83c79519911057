"""The harness's own ROS node: waits for the graph, sends goals, counts /goal_reached.

It runs on sim time and stamps the goals it sends with it, so the analysis knows when each
goal was sent. It polls: every topic is taken when the harness looks (every 50 ms of wall
time), so /clock costs it one take per look, not one wake per message.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Protocol

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from omni_humanoid_ros import topics
from omni_humanoid_ros.runtime import LeanNode, NodeRuntime
from omni_humanoid_tools.bag.recorder_node import GOALS_REACHED_KEY, PUBLISHERS_KEY
from omni_humanoid_tools.errors import RunError
from omni_humanoid_tools.node_registry import NODES


class _Processes(Protocol):
    def dead(self) -> dict[str, int]: ...


#: This node's name on the run's graph.
MONITOR_NODE = "omni_humanoid_run"
#: How long discovery may take to show another process's nodes here (s of wall time since
#: this node joined the domain): 0.1-1.6 s measured, but a participant that has ended its
#: initial announcements is found only at its next periodic one, every 3 s by default.
FOREIGN_DISCOVERY_S = 5.0


def foreign_nodes(seen: Sequence[str], expected: Sequence[str]) -> list[str]:
    """The node names on a run's domain that the run did not start: every name of ``seen``
    not in ``expected`` (the run's nodes), and each expected one seen more than once (a
    second graph on the same ROS_DOMAIN_ID), sorted.

    Example:
        >>> foreign_nodes(["plant", "plant", "observer", "teleop"], ["plant", "observer"])
        ['plant', 'teleop']
    """
    extra = [name for name in seen if name not in expected]
    twice = {name for name in seen if name in expected and seen.count(name) > 1}
    return sorted(set(extra) | twice)


class _MonitorNode(LeanNode):
    def __init__(self, context: rclpy.Context, lockstep: bool) -> None:
        super().__init__(MONITOR_NODE, context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.lockstep = lockstep
        self.reached_count = 0
        self.goal_pub = self.publisher(topics.GOAL_POINT)
        self.path_pub = self.publisher(topics.GOAL_PATH)
        self.recorder_matched: dict[str, int] | None = None
        self.recorder_goals_reached = 0
        #: The sim time (s) the plant reports the run ended at (lockstep), once it did.
        self.plant_end_s: float | None = None
        self.subscribe(topics.GOAL_REACHED, self._on_reached, polled=True)
        self.subscribe(topics.DIAGNOSTICS, self._on_diagnostics, polled=True)

    def _on_reached(self, msg: PointStamped) -> None:
        self.reached_count += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "plant":
                end = [kv.value for kv in status.values if kv.key == "run_end_s" and kv.value]
                if end:
                    self.plant_end_s = float(end[0])
            if status.name == "recorder":
                self.recorder_matched = {
                    kv.key.removeprefix(PUBLISHERS_KEY): int(kv.value) for kv in status.values
                    if kv.key.startswith(PUBLISHERS_KEY)}
                written = [int(kv.value) for kv in status.values
                           if kv.key == GOALS_REACHED_KEY]
                self.recorder_goals_reached = max([self.recorder_goals_reached, *written])

    def recorder_lagging(self) -> list[str]:
        """Recorded topics with publishers this node sees that the recorder has not
        matched yet (all of them before the recorder's first report)."""
        if self.recorder_matched is None:
            return ["(no report from the recorder yet)"]
        return [name for name, matched in self.recorder_matched.items()
                if matched < self.count_publishers(name)]


class RunMonitor:
    """A private rclpy context and node for one run.

    Args:
        domain_id: the run's ROS_DOMAIN_ID.
        lockstep: the run is in lockstep: the route goes out as one /goal_path (the run
            starts with it, docs/lockstep.md) and the plant's sim time may stay at 0 until
            then.
    """

    def __init__(self, domain_id: int, nodes: Sequence[str], *, lockstep: bool = False
                 ) -> None:
        self._context = rclpy.Context()
        # No rclpy signal handlers: Ctrl-C must reach the harness as KeyboardInterrupt so
        # that it stops every node before it exits.
        rclpy.init(context=self._context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.lockstep = lockstep
        self.domain_id = domain_id
        self._joined = time.monotonic()
        self.nodes = tuple(nodes)
        self.node = _MonitorNode(self._context, lockstep)
        self._runtime = NodeRuntime(self.node)

    @property
    def reached_count(self) -> int:
        """/goal_reached messages received so far."""
        return self.node.reached_count

    @property
    def plant_end_s(self) -> float | None:
        """The sim time (s) at which the plant ended a lockstep run, once it reported it."""
        return self.node.plant_end_s

    @property
    def sim_time_s(self) -> float:
        """The latest /clock, s (0 before the plant publishes)."""
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def spin_once(self, timeout_s: float) -> None:
        """Take what has arrived, waiting ``timeout_s`` (nothing wakes the harness earlier)."""
        self._runtime.spin_once(timeout_s)

    def wait_until_recorded(self, timeout_s: float) -> bool:
        """Spin until the recorder reports every /goal_reached this node saw as written
        (its /diagnostics); False after ``timeout_s`` of wall time."""
        end = time.monotonic() + timeout_s
        while self.node.recorder_goals_reached < self.node.reached_count:
            if time.monotonic() >= end:
                return False
            self.spin_once(0.05)
        return True

    def spin_for(self, duration_s: float) -> None:
        """Process callbacks for ``duration_s`` of wall time."""
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            self.spin_once(0.05)

    def wait_for_graph(self, processes: _Processes, timeout_s: float,
                       check_stop: Callable[[], None]) -> None:
        """Block until the plant, the observer, the controller and the recorder are up.

        Up means: the plant publishes /clock (free-running: and sim time runs), the
        observer publishes /observer/odom, the controller /wheel_cmd, every node of the
        run (``nodes``) whose registry entry subscribes the goal topic
        (the controller, the recorder, the foxglove_bridge) listens on it, matched with
        this node's publisher, and the recorder has matched every publisher of the
        recorded topics that this node sees (its /diagnostics say so), so that the bag
        misses nothing of the route. (A count of two listeners once let the goals go out
        to the recorder and the bridge before the position loop had subscribed: the route
        of ``run --foxglove`` never started.)

        ``check_stop`` is called on every iteration; it raises to abort the wait. Once the
        graph is up, :meth:`check_alone`.

        Raises:
            RunError: on timeout, when a node exits meanwhile, or with foreign nodes.
        """
        node = self.node
        goal_topic = topics.GOAL_PATH if self.lockstep else topics.GOAL_POINT
        publisher = node.path_pub if self.lockstep else node.goal_pub
        listeners = {name for name in self.nodes if goal_topic in NODES[name].subscribes}
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.spin_once(0.1)
            check_stop()
            dead = processes.dead()
            if dead:
                raise RunError(f"node(s) exited while starting: {dead}")
            clock_up = (node.count_publishers(topics.CLOCK.name) >= 1 if self.lockstep
                        else self.sim_time_s > 0.0)
            observer_up = node.count_publishers(topics.OBSERVER_ODOM.name) >= 1
            # The recorder is checked against the publishers this node sees: it must see
            # the controller's too, or a late one is recorded from its first match only
            # (a lockstep bag under load once lacked the first 0.87 s of /wheel_cmd).
            controller_up = node.count_publishers(topics.WHEEL_CMD.name) >= 1
            subscribers = node.get_subscriptions_info_by_topic(goal_topic.name)
            goal_listeners = {info.node_name for info in subscribers}
            # Discovery is per endpoint: also wait until our goal publisher has matched.
            matched = publisher.get_subscription_count() >= len(subscribers)
            if (clock_up and observer_up and controller_up and listeners <= goal_listeners
                    and matched and not node.recorder_lagging()):
                self.check_alone()
                return
        missing = listeners - {info.node_name
                               for info in node.get_subscriptions_info_by_topic(goal_topic.name)}
        raise RunError(
            f"the graph did not come up within {timeout_s:g} s (plant clock: "
            f"{node.count_publishers(topics.CLOCK.name) >= 1}, observer publishing: "
            f"{node.count_publishers(topics.OBSERVER_ODOM.name) >= 1}, controller "
            f"publishing: {node.count_publishers(topics.WHEEL_CMD.name) >= 1}, "
            f"{goal_topic.name} listeners missing: {', '.join(sorted(missing)) or 'none'}, "
            "recorder not yet matched "
            f"on: {', '.join(node.recorder_lagging()) or 'none'})")

    def check_alone(self, *, final: bool = False) -> None:
        """RunError if the domain holds nodes that are not the run's (:func:`foreign_nodes`).

        A second graph on the run's domain (a stale run, a stack that forced the same
        ROS_DOMAIN_ID) answers the goals too: once, a foreign position loop's /goal_reached
        popped a golden route's goal 1.8 m early. Discovery of another process's nodes
        can take a few seconds (:data:`FOREIGN_DISCOVERY_S`), so a graph that is up sooner
        may be found only during the route; the harness calls this every second until the
        route ends. The ``final`` look first waits until this node has been on the domain
        for :data:`FOREIGN_DISCOVERY_S` (a short lockstep route can end sooner).
        """
        while final and time.monotonic() - self._joined < FOREIGN_DISCOVERY_S:
            self.spin_once(0.05)
        seen = [name for name, _ in self.node.get_node_names_and_namespaces()]
        foreign = foreign_nodes(seen, [*self.nodes, MONITOR_NODE])
        if foreign:
            raise RunError(
                f"ROS_DOMAIN_ID {self.domain_id} has nodes this run did not start, or two of "
                f"one: {', '.join(foreign)}. Another graph is on this domain; stop it, or "
                "unset OMNI_HUMANOID_DOMAIN_ID so that the run takes a free domain")

    def send_goals(self, goals: Sequence[tuple[float, float]]) -> None:
        """Send the route: one /goal_point per goal, or in lockstep one /goal_path."""
        stamp = self.node.get_clock().now().to_msg()
        if self.lockstep:
            path = Path()
            path.header.stamp, path.header.frame_id = stamp, "odom"
            for x, y in goals:
                pose = PoseStamped()
                pose.header.stamp, pose.header.frame_id = stamp, "odom"
                pose.pose.position.x, pose.pose.position.y = float(x), float(y)
                pose.pose.orientation.w = 1.0
                path.poses.append(pose)
            self.node.path_pub.publish(path)
            return
        for x, y in goals:
            msg = PointStamped()
            msg.header.stamp = stamp
            msg.header.frame_id = "odom"
            msg.point.x, msg.point.y = float(x), float(y)
            self.node.goal_pub.publish(msg)

    def close(self) -> None:
        """Destroy the node and shut the private context down."""
        self._runtime.close()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self._context)
