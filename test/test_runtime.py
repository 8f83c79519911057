"""The nodes' runtime (omni_humanoid_ros.runtime): sim time from /clock taken as bytes."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.runtime import LeanNode, NodeRuntime


@pytest.fixture
def context() -> Iterator[rclpy.Context]:
    ctx = rclpy.Context()
    # 231-232: above the other modules' ranges (FastDDS allows at most 232).
    rclpy.init(context=ctx, domain_id=231 + os.getpid() % 2)
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


def sim_time_node(context: rclpy.Context, name: str) -> LeanNode:
    return LeanNode(name, context=context,
                    parameter_overrides=[Parameter("use_sim_time", value=True)])


def test_the_clock_follows_the_newest_clock_message(context: rclpy.Context) -> None:
    """The node's clock reads the newest /clock, with a /clock subscription of the node's
    own beside rclpy's (the runtime takes rclpy's as bytes and sets the clock from it)."""
    node = sim_time_node(context, "listener")
    own: list[bytes] = []
    node.subscribe(topics.CLOCK, own.append, raw=True)
    source = LeanNode("source", context=context)
    pub = source.publisher(topics.CLOCK)
    runtime = NodeRuntime(node)
    try:
        clock_sub = node.clock_subscription()
        assert clock_sub is not None and clock_sub.raw is False  # rclpy's, not ours
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            runtime.spin_once(0.05)
        assert pub.get_subscription_count() == 2
        def publish_and_take(msg: Clock | bytes) -> None:
            count = len(own)
            pub.publish(msg)
            while len(own) == count and time.monotonic() < deadline:
                runtime.spin_once(0.05)
            assert len(own) == count + 1

        for stamp_ns in (1_500_000_000, 2_250_000_000, 3_000_000_001):
            publish_and_take(cdr.encode_clock(stamp_ns))
            assert node.get_clock().now().nanoseconds == stamp_ns
        # A time before the epoch is skipped; the clock keeps the newest valid one.
        msg = Clock()
        msg.clock.sec = -5
        publish_and_take(msg)
        assert node.get_clock().now().nanoseconds == 3_000_000_001
    finally:
        runtime.close()
        node.destroy_node()
        source.destroy_node()


def test_a_node_without_sim_time_has_no_clock_subscription(context: rclpy.Context) -> None:
    node = LeanNode("wall", context=context)
    try:
        assert node.clock_subscription() is None
        node.subscribe(topics.CLOCK, lambda _data: None, raw=True)
        assert node.clock_subscription() is None  # a /clock of its own is not rclpy's
    finally:
        node.destroy_node()
