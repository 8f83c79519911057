"""A loop node's inputs (loop_node.LoopNode.input), in process: an input faster than the
loop is decoded only for the messages its ticks use; bad messages are counted."""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Callable, Iterator

import pytest
import rclpy

from omni_humanoid_control.velocity_loop_node import VelocityLoopNode
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import joint_state_bytes

MS = 1_000_000


@pytest.fixture
def node() -> Iterator[VelocityLoopNode]:
    # 229-230: outside the other modules' domain ranges (FastDDS allows at most 232).
    rclpy.init(domain_id=229 + os.getpid() % 2)
    loop = VelocityLoopNode()
    try:
        yield loop
    finally:
        loop.destroy_node()
        rclpy.shutdown()


def odometry(stamp_ns: int, x: float) -> bytes:
    return cdr.encode_odometry(cdr.OdometryData(
        stamp_ns, "odom", "base_link", (x, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (0.0,) * 36,
        (0.0,) * 6, (0.0,) * 36))


def one_publisher(callback: Callable[..., None]) -> Callable[[bytes], None]:
    """The callback fed as by one publisher: its message info numbers each message."""
    numbers = itertools.count(1)
    return lambda data: callback(data, {"publication_sequence_number": next(numbers)})


def test_odometry_is_decoded_only_where_a_tick_uses_it(node: VelocityLoopNode) -> None:
    callbacks = {s.topic_name: one_publisher(s.callback) for s in node.subscriptions}
    on_odom, on_ref = callbacks[topics.OBSERVER_ODOM.name], callbacks[topics.WHEEL_RATE_REF.name]
    for stamp in (0, 100 * MS):
        on_ref(joint_state_bytes(stamp, node.wheel_names, position=[0.0] * 4, velocity=[1.0] * 4))
    bad = {48 * MS: math.nan, 60 * MS: math.inf}  # 48 ms: no 50 Hz tick uses it
    for k in range(26):
        stamp = 4 * MS * k
        on_odom(odometry(stamp, bad.get(stamp, stamp / 1e9)))
    on_odom(b"\x00\x01\x00\x00\x01")  # cut short: its stamp cannot be read either
    assert node.diagnostics.counts == {(topics.OBSERVER_ODOM.name, "malformed"): 1}
    ticks = node.scheduler.due(0.0)
    assert [t.t_ns for t in ticks] == [20 * MS * j for j in range(6)]
    used = [t.inputs["odom"] for t in ticks]
    assert [u[0] if u else None for u in used] == [0, 20 * MS, 40 * MS, 56 * MS, 80 * MS,
                                                   100 * MS]  # 60 ms refused: 56 ms
    assert used[3] is not None and used[3][1][0][0] == pytest.approx(0.056)
    assert node.diagnostics.counts == {(topics.OBSERVER_ODOM.name, "malformed"): 1,
                             (topics.OBSERVER_ODOM.name, "non_finite"): 1}
    # A body cut short behind a readable stamp is counted when it is used: here by the
    # newest usable message, which the position loop's immediate brake reads.
    on_odom(odometry(104 * MS, 0.104))
    on_odom(odometry(108 * MS, 0.108)[:60])
    newest = node.scheduler.inputs["odom"].newest
    assert newest is not None and newest[0] == 104 * MS
    assert node.diagnostics.counts[topics.OBSERVER_ODOM.name, "malformed"] == 2
    # The 10 Hz wheel-rate reference is slower than the loop: checked as it comes.
    on_ref(joint_state_bytes(200 * MS, node.wheel_names, position=[0.0] * 4,
                             velocity=[math.nan] * 4))
    assert node.diagnostics.counts[topics.WHEEL_RATE_REF.name, "malformed"] == 1


def test_a_second_odometry_publisher_is_counted_and_never_used(node: VelocityLoopNode) -> None:
    """Two publishers on /observer/odom, interleaved: the loop keeps the first one's
    stream (stream_gate.PublisherGate) and counts the other's as foreign_publisher."""
    on_odom = next(s.callback for s in node.subscriptions
                   if s.topic_name == topics.OBSERVER_ODOM.name)
    for k in range(20):
        stamp = 4 * MS * k
        on_odom(odometry(stamp, 0.001 * k), {"publication_sequence_number": 100 + k})
        on_odom(odometry(stamp + 2 * MS, 5.0), {"publication_sequence_number": 1 + k})
    assert node.diagnostics.counts == {(topics.OBSERVER_ODOM.name, "foreign_publisher"): 20}
    newest = node.scheduler.inputs["odom"].newest
    assert newest is not None and newest[0] == 76 * MS
