"""The loop metrics of a recorded run (``loops.<node>`` of ``metrics.json``): timing.

Each loop's achieved rate and jitter from the header stamps of its output topic
(``LOOP_OUTPUT_TOPICS``); :mod:`omni_humanoid_tools.analysis.metrics` composes the tables.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_ros.topics import LOOP_OUTPUT_TOPICS
from omni_humanoid_tools.analysis.metric import Metric, by_key
from omni_humanoid_tools.analysis.run_data import RunData

#: The loops whose output is /wheel_cmd: pid_baseline shares it with acceleration_loop.
_SHARED_OUTPUT_LOOPS = {"pid_baseline": "acceleration_loop"}


@dataclass(frozen=True)
class Periods:
    """A loop's output stamps (s, sorted), its configured rate and its periods.

    ``periods_s`` and ``jitter_ms`` are empty with fewer than two distinct stamps. Jitter
    is ``|period - nominal|``; the nominal period is ``1/configured_rate_hz``, or the
    median period when no rate is configured.
    """

    topic: str
    configured_rate_hz: float | None
    stamps_s: FloatArray
    periods_s: FloatArray
    jitter_ms: FloatArray
    nominal_s: float | None = None

    @classmethod
    def of(cls, stamps_s: FloatArray, configured_rate_hz: float | None, topic: str = ""
           ) -> Periods:
        """The periods of ``stamps_s`` (any order)."""
        stamps = np.sort(np.asarray(stamps_s, dtype=float))
        if len(stamps) < 2 or stamps[-1] <= stamps[0]:
            return cls(topic, configured_rate_hz, stamps, np.empty(0), np.empty(0))
        periods = np.diff(stamps)
        nominal = (1.0 / configured_rate_hz if configured_rate_hz
                   else float(np.median(periods)))
        return cls(topic, configured_rate_hz, stamps, periods, np.abs(periods - nominal) * 1e3,
                   nominal)


def _missed_ticks(p: Periods) -> int:
    nominal = p.nominal_s
    if nominal is None:
        return 0
    gaps = p.periods_s[p.periods_s >= 1.5 * nominal]
    return int(np.sum(np.round(gaps / nominal) - 1))


def _when_periodic(f: Callable[[Periods], Any]) -> Callable[[Periods], float | None]:
    return lambda p: float(f(p)) if len(p.periods_s) else None


LOOP_METRICS: tuple[Metric[Periods], ...] = (
    Metric("output_topic", "", "its `LOOP_OUTPUT_TOPICS` entry, whose header stamps time it",
           lambda p: p.topic),
    Metric("configured_rate_hz", "Hz",
           "`configured_rate_hz` of its `/diagnostics` status (name = node name)",
           lambda p: p.configured_rate_hz),
    Metric("samples", "", "output messages", lambda p: len(p.stamps_s)),
    Metric("achieved_rate_hz", "Hz", "(samples - 1) / stamp span",
           _when_periodic(lambda p: (len(p.stamps_s) - 1) / (p.stamps_s[-1] - p.stamps_s[0]))),
    Metric("period_mean_ms", "ms", "mean period",
           _when_periodic(lambda p: np.mean(p.periods_s) * 1e3)),
    Metric("period_std_ms", "ms", "standard deviation of the periods",
           _when_periodic(lambda p: np.std(p.periods_s) * 1e3)),
    Metric("jitter_mean_ms", "ms", "mean of abs(period - nominal period)",
           _when_periodic(lambda p: np.mean(p.jitter_ms))),
    Metric("jitter_p99_ms", "ms", "99th percentile of abs(period - nominal period)",
           _when_periodic(lambda p: np.percentile(p.jitter_ms, 99))),
    Metric("jitter_max_ms", "ms", "largest abs(period - nominal period)",
           _when_periodic(lambda p: np.max(p.jitter_ms))),
    Metric("duplicate_ticks", "", "outputs stamped like the one before them",
           lambda p: int(np.sum(p.periods_s <= 0.0))),
    Metric("missed_ticks", "", "ticks missing in gaps of 1.5 nominal periods or more",
           lambda p: _missed_ticks(p)),
    Metric("longest_gap_ms", "ms", "the longest period", _when_periodic(
        lambda p: np.max(p.periods_s) * 1e3)),
)


def period_statistics(stamps_s: FloatArray, nominal_rate_hz: float | None) -> dict[str, Any]:
    """Achieved rate and jitter of a periodic output from its header stamps.

    Returns:
        ``samples``; ``achieved_rate_hz`` ((n-1)/span, Hz); ``period_mean_ms``,
        ``period_std_ms``, ``jitter_mean_ms``, ``jitter_p99_ms``, ``jitter_max_ms`` (ms).
        Values are None with fewer than two distinct stamps.

    Example:
        >>> s = period_statistics(np.array([0.0, 0.01, 0.021, 0.03]), 100.0)
        >>> round(s["achieved_rate_hz"], 3), round(s["jitter_max_ms"], 3)
        (100.0, 1.0)
    """
    periods = Periods.of(stamps_s, nominal_rate_hz)
    return {m.key: m.compute(periods) for m in LOOP_METRICS[2:]}


def reported_loops(run: RunData) -> list[str]:
    """The loops that ran: those reporting in /diagnostics, else those with output.

    /wheel_cmd is the output of both pid_baseline and acceleration_loop; without
    diagnostics it counts for pid_baseline only if the acceleration loop left no output.
    """
    loops = [n for n in LOOP_OUTPUT_TOPICS if n in run.configured_rates_hz]
    if loops:
        return loops
    with_output = [n for n, topic in LOOP_OUTPUT_TOPICS.items()
                   if len(run.loop_stamps_s.get(topic, ())) >= 2]
    return [n for n in with_output if _SHARED_OUTPUT_LOOPS.get(n) not in with_output]


LOOP = by_key(LOOP_METRICS)
