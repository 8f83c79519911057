"""omni_humanoid_tools.harness.bench: the machine-state probe reported with each stack run,
and the bench command's per-target options."""

from __future__ import annotations

import pytest

from omni_humanoid_tools.harness.bench import PROBE_SLEEP_S, wake_probe
from omni_humanoid_tools.harness.cli import main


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


@pytest.mark.parametrize("argv", [["plant", "--rtf=1"], ["recorder", "--routes=3"],
                                  ["odometry", "--lockstep"], ["stack", "--time-step=0.001"]])
def test_an_option_of_another_target_is_an_error(argv: list[str],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    # Each target parses its own options: nothing is silently ignored.
    assert main(["bench", *argv]) == 2
    assert f"unrecognized arguments: {' '.join(argv[1:])}" in capsys.readouterr().err
