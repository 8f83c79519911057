"""The recorder's log times (omni_humanoid_tools.bag.log_times), as rosbag2 records them."""

from __future__ import annotations

from omni_humanoid_tools.bag.log_times import LogClock


def test_sim_time_logs_at_the_clock_received_before_and_early_messages_wait() -> None:
    clock = LogClock[str](sim_time=True)
    assert clock.log(100, "pose 0") == []
    assert clock.log(101, "/clock 1", clock_ns=1_000) == []  # the clock before it: none yet
    assert clock.log(102, "/clock 0", clock_ns=0) == [
        ("pose 0", 1_000), ("/clock 1", 1_000), ("/clock 0", 1_000)]
    assert clock.log(103, "pose 1") == [("pose 1", 1_000)]  # a zero /clock is no time
    assert clock.log(104, "/clock 2", clock_ns=2_000) == [("/clock 2", 1_000)]
    assert clock.log(105, "pose 2") == [("pose 2", 2_000)]
    assert clock.rest() == []


def test_messages_without_a_clock_are_written_at_zero_when_the_bag_closes() -> None:
    clock = LogClock[str](sim_time=True)
    clock.log(100, "pose 0")
    clock.log(101, "pose 1")
    assert clock.rest() == [("pose 0", 0), ("pose 1", 0)]
    assert clock.rest() == []


def test_without_sim_time_the_receive_time_is_the_log_time() -> None:
    clock = LogClock[str](sim_time=False)
    assert clock.log(100, "pose 0") == [("pose 0", 100)]
    assert clock.log(101, "/clock", clock_ns=5) == [("/clock", 101)]
    assert clock.rest() == []
