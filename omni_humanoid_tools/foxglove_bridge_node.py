"""The ``foxglove_bridge`` node: the live graph in the Foxglove app, over a websocket.

Every topic of the table (:data:`omni_humanoid_ros.topics.ALL_TOPICS`) is subscribed raw,
as the recorder does, and forwarded as CDR with its ``ros2msg`` schema
(:mod:`omni_humanoid_tools.live_view`). /tf carries both trees, built from each
/observer/odom (``odom -> base_footprint -> base_link``) and /sim/ground_truth (``world ->
ground_truth/...``), and the moving joints of the URDF (wheels, rollers, trunk, arms) from
each /joint_states, by :mod:`omni_humanoid_ros.tf` through the frames modules, as the
recorder builds them; /tf_static the fixed frames; the URDF is served as the asset
``package://omni_humanoid/urdf/omni_humanoid.urdf``. The server binds ``host`` (127.0.0.1
by default; another address logs a WARN saying what it exposes).

It never slows the control chain: it is no lockstep node, its subscriptions are best
effort and keep last ``queue_depth`` (only the transient-local /robot_description and
/goal_path are reliable, depth 1), it is polled every ``poll_period_s`` of wall time, and
foxglove-sdk drops the oldest messages for a slow client.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, cast

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import Capability
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from omni_humanoid_core import frames
from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_core.param_schema import ParameterError
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_ros import tf
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_ros.topics import (
    ALL_TOPICS,
    GROUND_TRUTH,
    JOINT_STATES,
    OBSERVER_ODOM,
    TF,
    TF_STATIC,
    QosKind,
    Topic,
    message_class,
)
from omni_humanoid_sim.robot_model import build_urdf
from omni_humanoid_tools.config import FoxgloveBridgeConfig
from omni_humanoid_tools.live_view import AssetServer, channel_schema, exposure_warning


def _channel(topic: Topic) -> Channel:
    schema = channel_schema(topic)
    return Channel(topic.name, message_encoding=schema.message_encoding,
                   schema=Schema(name=schema.name, encoding=schema.encoding, data=schema.data))


class FoxgloveBridgeNode(LeanNode):
    """Serves the graph, its TF and the URDF to Foxglove clients."""

    def __init__(self) -> None:
        super().__init__("foxglove_bridge")
        config = declare_config(FoxgloveBridgeConfig, self)
        robot = load_robot_config()
        height = frames.base_height_m(robot)
        joints = JointFrames.from_urdf(build_urdf(robot))
        self._tf_builders: dict[str, Callable[[bytes], bytes]] = {
            OBSERVER_ODOM.name: lambda data: tf.estimate_tf_bytes(data, height),
            GROUND_TRUTH.name: lambda data: tf.truth_tf_bytes(data, height),
            JOINT_STATES.name: lambda data: tf.joint_tf_bytes(data, joints)}
        self._channels = {t.name: _channel(t) for t in (*ALL_TOPICS, TF, TF_STATIC)}
        self._static_tf = tf.static_tf_bytes(0, robot)
        self._latched: dict[str, bytes] = {}
        self.forwarded = 0
        self.assets = AssetServer()
        try:
            self.server = foxglove.start_server(
                name="omni_humanoid", host=config.host, port=config.port,
                capabilities=[Capability.Time], supported_encodings=["cdr"],
                asset_handler=self.assets)
        except Exception as exc:  # foxglove-sdk raises its own error types
            raise ParameterError(
                f"parameters 'host'/'port': cannot serve on {config.host}:{config.port}: "
                f"{exc}") from None
        best_effort = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=config.queue_depth,
                                 reliability=ReliabilityPolicy.BEST_EFFORT,
                                 durability=DurabilityPolicy.VOLATILE)
        for topic in ALL_TOPICS:
            latched = topic.qos == QosKind.PATH
            self._subscribe(topic, profile_for(topic.qos) if latched else best_effort, latched)
        self._send_latched()
        self.every(config.poll_period_s, self._broadcast_time)
        self.every(config.latched_period_s, self._send_latched)
        self.diagnostics = DiagnosticsReporter(self, self._report)
        url = f"ws://{config.host}:{self.server.port}"
        self.get_logger().info(f"foxglove bridge on {url}: {len(self._channels)} channels")
        warning = exposure_warning(config.host, self.server.port)
        if warning:
            self.get_logger().warning(warning)

    def _subscribe(self, topic: Topic, qos: QoSProfile, latched: bool) -> None:
        name = topic.name
        channel = self._channels[name]
        tree = self._tf_builders.get(name)

        def callback(data: bytes) -> None:
            now_ns = self._now_ns()
            channel.log(data, log_time=now_ns)
            self.forwarded += 1
            if latched:
                self._latched[name] = data
            if tree is not None:
                try:
                    transforms = tree(data)
                except ValueError as exc:
                    self.diagnostics.count(name, "no tf")
                    self.get_logger().warning(f"{name}: no /tf for this message: {exc}",
                                              throttle_duration_sec=5.0)
                    return
                self._channels[TF.name].log(transforms, log_time=now_ns)

        handler = cast("Callable[[Any], None]", callback)
        self.poll(self.create_subscription(message_class(topic.type), name, handler, qos,
                                           raw=True))

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _broadcast_time(self) -> None:
        self.server.broadcast_time(self._now_ns())

    def _send_latched(self) -> None:
        """/tf_static and the latched topics again, for clients that connected since."""
        now_ns = self._now_ns()
        self._channels[TF_STATIC.name].log(self._static_tf, log_time=now_ns)
        for name, data in self._latched.items():
            self._channels[name].log(data, log_time=now_ns)

    def _report(self) -> Report:
        return Report({"messages_forwarded": str(self.forwarded),
                       "assets_fetched": str(self.assets.fetched),
                       "assets_refused": str(self.assets.refused)},
                      message=f"serving on port {self.server.port}")

    def destroy_node(self) -> None:
        """Stop the websocket server, then destroy the node."""
        self.server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the bridge; returns the exit code (2 for a bad parameter or a taken port)."""
    return run_node(FoxgloveBridgeNode, args)


if __name__ == "__main__":
    sys.exit(main())
