"""/diagnostics as every node reports it (omni_humanoid_ros.diagnostics), without a node."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from omni_humanoid_ros.diagnostics import (
    DiagnosticsReporter,
    Level,
    NodeHealth,
    Report,
    Silence,
)
from omni_humanoid_ros.topics import DIAGNOSTICS, Topic


def test_a_fault_comes_first_then_silence_then_new_counts_then_the_warning() -> None:
    health = NodeHealth([Silence("input", "inputs_silent_s")], now_s=0.0)
    health.count("/observer/odom", "malformed")
    report = Report({"fault": "stale inputs: odom"}, fault="stale inputs: odom",
                    warning="slow", message="running")
    assert health.status(report, now_s=2.0) == (
        Level.ERROR, "stale inputs: odom",
        {"fault": "stale inputs: odom", "inputs_silent_s": "2.0",
         "/observer/odom malformed": "1"})
    # Silent for 2 s (wall): an error, over the new count (which it takes as reported).
    health.count("/observer/odom", "malformed")
    assert health.status(Report(message="running"), now_s=2.0)[:2] == (
        Level.ERROR, "no input for 2.0 s (wall)")
    health.received("input", now_s=2.5)
    health.count("/observer/odom", "non_finite")
    health.count("/observer/odom", "non_finite")
    level, message, values = health.status(Report(warning="slow"), now_s=3.0)
    assert (level, message) == (
        Level.WARN, "rejected since the last report: 2 /observer/odom non_finite")
    assert values["/observer/odom malformed"] == "2" and values["inputs_silent_s"] == "0.5"
    assert health.status(Report(warning="slow"), now_s=3.0)[:2] == (Level.WARN, "slow")
    assert health.status(Report(message="converged"), now_s=3.0)[:2] == (
        Level.OK, "converged")


def test_each_silent_input_is_named_and_only_expected_ones_are_errors() -> None:
    names = ["/arm_target", "/sim/joint_states"]
    health = NodeHealth([Silence.of_topic(n) for n in names], now_s=0.0)
    health.received("/sim/joint_states", now_s=1.0)
    level, message, values = health.status(Report(), now_s=2.5)
    assert (level, message) == (
        Level.ERROR, "no /arm_target for 2.5 s (wall); no /sim/joint_states for 1.5 s (wall)")
    assert values == {"/arm_target silent_s": "2.5", "/sim/joint_states silent_s": "1.5"}
    assert health.status(Report(), now_s=2.5, expected=[])[:2] == (Level.OK, "ok")
    with pytest.raises(KeyError, match="unknown input"):
        health.received("/imu", now_s=3.0)


def test_counts_can_take_another_key_and_message() -> None:
    health = NodeHealth(now_s=0.0, count_key="{source}_{reason}", counted="in the last period: ")
    health.count("imu", "out_of_order")
    health.count("encoders", "implausible_jump")
    level, message, values = health.status(Report({"fusion_mode": "filter"}), now_s=0.5)
    assert level is Level.WARN
    assert message == "in the last period: 1 encoders implausible_jump, 1 imu out_of_order"
    assert values == {"fusion_mode": "filter", "encoders_implausible_jump": "1",
                      "imu_out_of_order": "1"}


class FakeNode:
    """The four things a reporter needs of a LeanNode."""

    def __init__(self) -> None:
        self.published: list[DiagnosticArray] = []
        self.timers: list[tuple[float, Callable[[], None]]] = []

    def get_name(self) -> str:
        return "encoders"

    def get_clock(self) -> Any:
        raise AssertionError("the stamp is the node's own here")

    def publisher(self, topic: Topic) -> Any:
        assert topic is DIAGNOSTICS
        return self

    def publish(self, msg: DiagnosticArray) -> None:
        self.published.append(msg)

    def every(self, period_s: float, callback: Callable[[], None]) -> None:
        self.timers.append((period_s, callback))


def test_the_reporter_publishes_one_status_named_after_its_node() -> None:
    node = FakeNode()
    reporter = DiagnosticsReporter(node, lambda: Report({"published": "7"}),
                                   inputs=[Silence.of_topic("/sim/joint_states")],
                                   stamp_ns=lambda: 12_000_000_004, period_s=0.5,
                                   hardware_id="pybullet")
    assert [period for period, _ in node.timers] == [0.5]
    reporter.received("/sim/joint_states")
    reporter.count("/sim/joint_states", "malformed")
    node.timers[0][1]()  # the wall-clock timer fires
    (msg,) = node.published
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 4)
    (status,) = msg.status
    assert (status.name, status.hardware_id, status.level) == ("encoders", "pybullet", b"\x01")
    assert status.message == "rejected since the last report: 1 /sim/joint_states malformed"
    values = {kv.key: kv.value for kv in status.values}
    assert values["published"] == "7" and values["/sim/joint_states malformed"] == "1"
    assert reporter.counts == {("/sim/joint_states", "malformed"): 1}
    reporter.publish()
    assert node.published[-1].status[0].level == b"\x00"  # nothing new since
