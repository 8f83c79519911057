"""Loop rate/jitter statistics and input freshness."""

from __future__ import annotations

import math

import pytest

from omni_humanoid_core.loop_health import InputFreshness, LoopRateMonitor
from omni_humanoid_core.ticks import Tick

MS = 1_000_000


def test_rate_and_jitter_of_a_jittery_loop() -> None:
    mon = LoopRateMonitor(nominal_rate_hz=100.0, window=1000)
    t = 0.0
    for i in range(501):
        mon.tick(t)
        t += 0.010 + (0.002 if i % 2 else -0.002)  # periods alternate 8 ms and 12 ms
    assert mon.achieved_rate_hz() == pytest.approx(100.0, rel=1e-3)
    assert mon.jitter_p99_ms() == pytest.approx(2.0, abs=1e-6)


def test_rate_before_two_ticks_is_nan() -> None:
    mon = LoopRateMonitor(nominal_rate_hz=10.0)
    mon.tick(1.0)
    assert math.isnan(mon.achieved_rate_hz())


def test_freshness() -> None:
    fresh = InputFreshness(("odom", "accel"), timeout_s=0.2)
    assert fresh.stale(0.0) == ["odom", "accel"]
    fresh.mark("odom", 1.0)
    fresh.mark("accel", 1.1)
    assert fresh.stale(1.15) == []
    assert fresh.stale(1.25) == ["odom"]
    with pytest.raises(KeyError):
        fresh.mark("nope", 1.0)


def test_slow_producer_gets_three_periods() -> None:
    # A 10 Hz producer is stale after 0.3 s, not after the 0.2 s default.
    fresh = InputFreshness(("ref", "odom"), timeout_s=0.2, producer_periods_s={"ref": 0.1})
    fresh.mark("ref", 1.0)
    fresh.mark("odom", 1.0)
    assert fresh.timeout_for("ref") == pytest.approx(0.3)
    assert fresh.stale(1.25) == ["odom"]
    assert fresh.stale(1.31) == ["ref", "odom"]
    with pytest.raises(KeyError):
        InputFreshness(("a",), 0.2, producer_periods_s={"b": 0.1})


def test_stale_at_a_tick_marks_its_messages_and_names_a_missing_one() -> None:
    fresh = InputFreshness(("odom", "ref"), timeout_s=0.2)
    first = Tick(1000 * MS, 0.1, {"odom": (990 * MS, "o"), "ref": (1000 * MS, "r")}, True)
    assert fresh.stale_at(first) == [] and first.value("ref") == "r"
    # 250 ms later: odom's last message is 260 ms old, ref has none at the tick.
    late = Tick(1250 * MS, 0.25, {"odom": (990 * MS, "o"), "ref": None}, False)
    assert fresh.stale_at(late) == ["odom", "ref"]
    with pytest.raises(KeyError, match="no 'ref' message"):
        late.value("ref")



def test_rate_counts_published_ticks_over_sim_time_in_bursts() -> None:
    """The acceleration loop without an observer: its 250 Hz grid is released by the
    50 Hz /clock five ticks at a time, each publishing zeros. Published ticks over sim
    time: 250 Hz, however bursty the wall-clock release; no shortfall."""
    monitor = LoopRateMonitor(250.0)
    for clock_k in range(1, 101):  # two seconds of 50 Hz /clock
        for k in range(5 * (clock_k - 1), 5 * clock_k):
            monitor.tick(k * 0.004)
    assert monitor.achieved_rate_hz() == pytest.approx(250.0, rel=1e-9)
    assert monitor.shortfall() == ""


def test_a_loop_that_cannot_tick_at_its_rate_says_so() -> None:
    """Only every fifth tick published (e.g. a 250 Hz loop whose ticks after each /clock
    were skipped): 50 Hz, and the shortfall names it; not before a second of sim time."""
    monitor = LoopRateMonitor(250.0)
    for k in range(0, 50, 5):
        monitor.tick(k * 0.004)
    assert monitor.shortfall() == ""  # 0.18 s: too short to judge
    for k in range(50, 600, 5):
        monitor.tick(k * 0.004)
    assert monitor.achieved_rate_hz() == pytest.approx(50.0)
    assert monitor.shortfall() == "published 50.0 Hz of ticks, below the configured 250 Hz"
    assert LoopRateMonitor(250.0).shortfall(min_ratio=0.1) == ""
