"""omni_humanoid_tools.harness.bench: the machine-state probe reported with each stack run."""

from __future__ import annotations

import pytest

from omni_humanoid_tools.harness.bench import PROBE_SLEEP_S, wake_probe


def test_wake_probe_takes_the_median_of_samples_after_each_sleep() -> None:
    # A fake clock: each timed sample costs 3 us, or 10 us right after a sleep, except one
    # outlier per mode, which the median ignores.
    sleeps: list[float] = []
    reads: list[int] = []
    costs = iter([3_000, 3_000, 900_000, 10_000, 10_000, 900_000])

    def clock() -> int:
        if len(reads) % 2 == 0:
            reads.append(0)
            return 0
        reads.append(1)
        return next(costs)

    probe = wake_probe(3, sleep=sleeps.append, clock_ns=clock)
    assert probe == {"work_us_hot": pytest.approx(3.0), "work_us_after_sleep": pytest.approx(10.0)}
    assert sleeps == [PROBE_SLEEP_S] * 3


def test_wake_probe_measures_real_work() -> None:
    probe = wake_probe(20)
    assert 0.0 < probe["work_us_hot"] < 10_000.0
    assert 0.0 < probe["work_us_after_sleep"] < 10_000.0
