"""Loop ticks and sensor order from stamps (core.ticks, core.sensor_merge): the lockstep
contract that makes runs repeat bit for bit, and the free-running grace."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_humanoid_core.sensor_merge import SampleMerge
from omni_humanoid_core.ticks import (
    Deferred,
    InputHistory,
    TickScheduler,
    last_due_ns,
    period_ns,
)

MS = 1_000_000


def _messages() -> list[tuple[str, int, Any]]:
    """100 ms of an acceleration loop's inputs: odom and accel at 250 Hz, accel_ref at 50."""
    out: list[tuple[str, int, Any]] = []
    for k in range(26):
        t = 4 * MS * k
        out += [("odom", t, f"o{k}"), ("accel", t, f"a{k}")]
        if t % (20 * MS) == 0:
            out.append(("accel_ref", t, f"r{t // MS}"))
    return out


def _run(order: list[tuple[str, int, Any]], lockstep: bool) -> list[tuple[int, tuple[Any, ...]]]:
    sched = TickScheduler(250.0, {"odom": 250.0, "accel": 250.0, "accel_ref": 50.0},
                          lockstep=lockstep)
    ran = []
    for name, stamp, value in order:
        sched.offer(name, stamp, value)
        for tick in sched.due(0.0):
            ran.append((tick.t_ns, tuple(v[1] if v else None for v in tick.inputs.values())))
    return ran


def test_lockstep_ticks_use_each_producers_last_due_message() -> None:
    ran = _run(_messages(), lockstep=True)
    assert [t for t, _ in ran] == [4 * MS * k for k in range(26)]  # none skipped or repeated
    assert ran[5] == (20 * MS, ("o5", "a5", "r20"))
    assert ran[7] == (28 * MS, ("o7", "a7", "r20"))  # the 50 Hz producer's tick at 20 ms


@settings(max_examples=60, deadline=None)
@given(st.randoms(use_true_random=False))
def test_lockstep_is_independent_of_arrival_order(rnd: Any) -> None:
    """Any interleaving of the three in-order streams gives the same ticks and inputs."""
    streams: dict[str, list[tuple[str, int, Any]]] = {}
    for msg in _messages():
        streams.setdefault(msg[0], []).append(msg)
    order: list[tuple[str, int, Any]] = []
    while any(streams.values()):
        name = rnd.choice([n for n, q in streams.items() if q])
        order.append(streams[name].pop(0))
    assert _run(order, lockstep=True) == _run(_messages(), lockstep=True)


def test_lockstep_waits_for_a_late_producer_and_for_the_nodes_own_condition() -> None:
    sched = TickScheduler(250.0, {"odom": 250.0, "accel_ref": 50.0}, lockstep=True)
    sched.offer("odom", 0, "o0")
    assert sched.due(100.0) == [] and sched.waiting_for() == ["accel_ref"]
    sched.offer("accel_ref", 0, "r0")
    assert sched.due(0.0, ready=False) == []  # e.g. no goal yet
    (tick,) = sched.due(0.0)
    assert tick.t_ns == 0 and tick.complete


def test_free_running_passes_over_a_dead_producer_after_the_grace() -> None:
    sched = TickScheduler(250.0, {"odom": 250.0, "accel_ref": 50.0}, grace_s=0.005)
    sched.offer("accel_ref", 0, "r0")
    sched.offer("odom", 0, "o0")
    assert [t.t_ns for t in sched.due(10.0)] == [0]
    sched.offer("odom", 4 * MS, "o1")  # accel_ref's last due tick is still 0 ms: complete
    assert [(t.t_ns, t.complete) for t in sched.due(10.0)] == [(4 * MS, True)]
    sched.offer("odom", 20 * MS, "o5")
    ticks = sched.due(10.001)
    assert [t.t_ns for t in ticks] == [8 * MS, 12 * MS, 16 * MS]
    assert sched.due(10.004) == []  # tick 20 ms waits for accel_ref of 20 ms ...
    (late,) = sched.due(10.0062)  # ... for the grace only
    assert late.t_ns == 20 * MS and not late.complete
    assert late.inputs["accel_ref"] == (0, "r0")  # the newest there is, stale by its stamp


def test_a_dead_producer_costs_a_backlog_one_grace_not_one_per_tick() -> None:
    # The 50 Hz accel_ref stops after 0 ms while odom comes five ticks at a time (a loop
    # catching up). Each tick waiting its own 5 ms grace held the 250 Hz loop at 200 Hz
    # until the backlog overflowed and ticks were skipped (92 on a loaded start-up).
    sched = TickScheduler(250.0, {"odom": 250.0, "accel_ref": 50.0}, grace_s=0.005)
    sched.offer("accel_ref", 0, "r0")
    sched.offer("odom", 0, "o0")
    assert [t.t_ns for t in sched.due(10.0)] == [0]
    sched.offer("odom", 40 * MS, "o10")
    assert [t.t_ns for t in sched.due(10.0)] == [4 * MS, 8 * MS, 12 * MS, 16 * MS]
    assert sched.due(10.001) == []  # 20 ms waits for accel_ref ...
    late = sched.due(10.0051)  # ... once: the ticks due with it follow at once
    assert [t.t_ns for t in late] == [20 * MS + k * 4 * MS for k in range(6)]
    assert [t.complete for t in late] == [False] * 6
    sched.offer("odom", 44 * MS, "o11")  # a tick due later gets its own grace
    assert sched.due(10.0052) == []
    assert [t.t_ns for t in sched.due(10.0103)] == [44 * MS]
    assert sched.missed == 0


def test_backlog_beyond_the_limit_is_counted_as_missed() -> None:
    sched = TickScheduler(250.0, {"odom": 250.0}, max_backlog=10)
    sched.offer("odom", 0, None)
    sched.offer("odom", 100 * MS, None)
    ticks = sched.due(0.0)
    assert len(ticks) == 10 and ticks[-1].t_ns == 100 * MS and sched.missed == 16
    assert ticks[1].dt_s == pytest.approx(0.004)


def _slow_loop(bad: set[int], lazy: bool, lockstep: bool) -> tuple[list[Any], list[int]]:
    """A 10 Hz loop on 250 Hz odometry for 0.5 s, the messages of ``bad`` indices refused
    by the decoder: offered decoded (refused ones left out) or deferred."""
    decoded: list[int] = []

    def decode(k: int) -> str | None:
        decoded.append(k)
        return None if k in bad else f"o{k}"

    sched = TickScheduler(10.0, {"odom": 250.0}, lockstep=lockstep)
    if lazy:
        sched.defer("odom", decode)
    ran = []
    for k in range(126):
        if lazy:
            sched.offer("odom", 4 * MS * k, Deferred(k))
        elif (value := decode(k)) is not None:
            sched.offer("odom", 4 * MS * k, value)
        ran += [(tick.t_ns, tick.inputs["odom"]) for tick in sched.due(0.0)]
    return ran, decoded


@settings(max_examples=60, deadline=None)
@given(bad=st.sets(st.integers(1, 124)), lockstep=st.booleans())
def test_a_deferred_input_gives_the_ticks_of_a_decoded_one(bad: set[int],
                                                           lockstep: bool) -> None:
    """Deferred, only the messages ticks use are decoded, and a refused one is passed over
    to the one before, exactly as if it had been left out. (The first and the last message
    are good: a deferred first message starts the schedule whatever its content, and
    decoded, a refused last one would leave the last tick waiting.)"""
    eager, _ = _slow_loop(bad, lazy=False, lockstep=lockstep)
    lazy, decoded = _slow_loop(bad, lazy=True, lockstep=lockstep)
    assert lazy == eager
    # One message per tick (stamps 0, 0.1, ... 0.5 s), and the refused ones before it.
    assert len(decoded) == len(set(decoded)) <= 6 + len(bad)
    assert {k for k in decoded if k not in bad} == {
        max(i for i in range(25 * j + 1) if i not in bad) for j in range(6)}


def test_a_refused_first_deferred_message_starts_the_schedule_without_a_value() -> None:
    """Its stamp counts (the loop's first tick is due), its value does not: the tick has
    no input, which a loop treats as stale (zero outputs). After a restart (a stamp far
    before the loop's time), deferred messages are decoded afresh."""
    sched = TickScheduler(50.0, {"odom": 250.0}, lockstep=True)
    sched.defer("odom", lambda k: None if k == "bad" else k)
    sched.offer("odom", 0, Deferred("bad"))
    assert [(t.t_ns, t.inputs["odom"]) for t in sched.due(0.0)] == [(0, None)]
    for k in range(1, 6):
        sched.offer("odom", 4 * MS * k, Deferred(f"o{k}"))
    assert [(t.t_ns, t.inputs["odom"]) for t in sched.due(0.0)] == [(20 * MS, (20 * MS, "o5"))]
    sched.offer("odom", 10_000 * MS, Deferred("far"))  # ahead: a clock reset comes next
    sched.offer("odom", 0, Deferred("new"))
    assert sched.restarts == 1
    assert [(t.t_ns, t.inputs["odom"]) for t in sched.due(0.0)] == [(0, (0, "new"))]


def test_a_deferred_message_without_a_decoder_is_refused_loudly() -> None:
    history = InputHistory(4 * MS)
    history.add(0, Deferred(b"raw"))
    with pytest.raises(TypeError, match="without a decoder"):
        history.at(0)


def test_out_of_order_and_restarted_stamps() -> None:
    sched = TickScheduler(50.0, {"odom": 250.0})
    sched.offer("odom", 5000 * MS, None)
    assert not sched.offer("odom", 4999 * MS, None) and sched.rejected == 1
    assert sched.offer("odom", 0, None) and sched.restarts == 1  # a new run's clock
    assert sched.next_tick_ns == 0


def test_a_clock_far_ahead_of_the_data_runs_no_backlog() -> None:
    """A /clock 30 s ahead of every input (a bogus or jumping clock) is ignored; a clock
    within a second of the data still lets a dead producer go stale."""
    sched = TickScheduler(50.0, {"odom": 250.0})
    sched.offer("odom", 1000 * MS, None)
    sched.offer_time(31_000 * MS)
    assert sched.ignored_times == 1 and sched.time_ns == 1000 * MS
    assert [t.t_ns for t in sched.due(0.0)] == [1000 * MS]
    sched.offer_time(1500 * MS)  # the producer went silent; the clock goes on
    ticks = [t for k in range(200) for t in sched.due(1.0 + 0.01 * k)]  # each after a grace
    assert ticks[-1].t_ns == 1500 * MS and sched.ignored_times == 1
    assert ticks[-1].inputs["odom"] == (1000 * MS, None)  # 0.5 s old: stale for the node


def test_grid_helpers() -> None:
    assert period_ns(250.0) == 4 * MS and last_due_ns(39 * MS, 20 * MS) == 20 * MS
    with pytest.raises(ValueError, match="rate_hz"):
        period_ns(0.0)


def _merge_all(order: list[tuple[str, int]], lockstep: bool) -> list[tuple[int, tuple[str, ...]]]:
    merge = SampleMerge(("imu", "encoders"), lockstep=lockstep)
    out = []
    for stream, stamp in order:
        merge.push(stream, stamp, f"{stream}{stamp}")
        out += [(r.stamp_ns, tuple(v for _, v in r.samples)) for r in merge.release(0.0)]
    return out


def test_merge_takes_imu_before_encoders_at_one_stamp_whatever_arrives_first() -> None:
    a = _merge_all([("encoders", 0), ("imu", 0), ("encoders", 4), ("imu", 4)], True)
    b = _merge_all([("imu", 0), ("imu", 4), ("encoders", 0), ("encoders", 4)], True)
    assert a == b == [(0, ("imu0", "encoders0")), (4, ("imu4", "encoders4"))]


def test_merge_of_unequal_rates_waits_for_the_slower_stream() -> None:
    merge = SampleMerge(("imu", "encoders"), lockstep=True)
    for t in (0, 4, 8):
        merge.push("imu", t, t)
    merge.push("encoders", 0, 0)
    assert [r.stamp_ns for r in merge.release(0.0)] == [0]  # 4 and 8 wait for encoders
    merge.push("encoders", 10, 10)
    assert [r.stamp_ns for r in merge.release(0.0)] == [4, 8]  # 10: imu has not reached it


def test_free_running_merge_passes_over_a_dead_stream() -> None:
    merge = SampleMerge(("imu", "encoders"), grace_s=0.005)
    merge.push("encoders", 0, "e0")
    merge.push("imu", 0, "i0")
    assert [r.complete for r in merge.release(1.0)] == [True]
    merge.push("imu", 4, "i4")
    assert merge.release(1.0) == [] and merge.lagging(4) == ["encoders"]
    (late,) = merge.release(1.006)
    assert late.stamp_ns == 4 and not late.complete and not late.repeat
    assert not merge.push("encoders", 3, "e3")  # older than what was released: dropped
    assert merge.dropped["encoders"] == 1
    # The passed-over sample of the stamp released comes: taken, as a repeat of stamp 4
    # (the observer must not publish that stamp twice).
    assert merge.push("encoders", 4, "e4")
    (repeat,) = merge.release(1.007)
    assert (repeat.stamp_ns, repeat.samples, repeat.repeat) == (4, (("encoders", "e4"),), True)
    merge.push("imu", 8, "i8")
    merge.push("encoders", 8, "e8")
    (after,) = merge.release(1.008)
    assert after.stamp_ns == 8 and after.complete and not after.repeat
