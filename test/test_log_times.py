"""The recorder's log times (omni_humanoid_tools.bag.log_times), as rosbag2 records them."""

from __future__ import annotations

import random

from omni_humanoid_tools.bag.log_times import LogClock, StampedLog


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


def lockstep_stream(ticks: int) -> list[tuple[str, int]]:
    """(topic, stamp ns) in a lockstep run's causal order: at each 4 ms step the plant's
    /clock (every 20 ms) and truth, then the chain's command; the route at the start."""
    stream = [("/clock", 0), ("/truth", 0), ("/goal_path", 0)]
    for k in range(ticks):
        t = k * 4_000_000
        stream.append(("/cmd", t))
        if (k + 1) % 5 == 0:
            stream.append(("/clock", t + 4_000_000))
        stream.append(("/truth", t + 4_000_000))
    return stream


def test_lockstep_log_times_are_those_of_receive_order_computed_from_stamps() -> None:
    """In causal order :class:`StampedLog` gives every message the log time LogClock
    gives it; received in another order (each message, /clock too, late by up to 30
    messages, about 50 ms of sim time: half the hold), the same log times and order."""
    stream = lockstep_stream(200)
    clock = LogClock[tuple[str, int]](sim_time=True)
    expected = []
    for i, (topic, stamp) in enumerate(stream):
        expected += clock.log(i, (topic, stamp), stamp if topic == "/clock" else None)
    rng = random.Random(4)
    shuffled = sorted(enumerate(stream), key=lambda item: item[0] + rng.uniform(0, 30))
    outputs = []
    for order in (list(enumerate(stream)), shuffled):
        log = StampedLog[tuple[str, int]](hold_ns=100_000_000)
        written = []
        for seq, (topic, stamp) in order:
            log.add(stamp, (topic, stamp), topic, seq, clock=topic == "/clock")
            written += log.release()
        outputs.append(written + log.release(everything=True))
    stamped_of_causal = outputs[0]
    assert sorted(stamped_of_causal, key=repr) == sorted(expected, key=repr)
    assert outputs[1] == outputs[0]
    log_times = [t for _item, t in outputs[0]]
    assert log_times == sorted(log_times) and log_times[0] == 20_000_000
