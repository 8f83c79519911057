"""The summary of a sweep (``omni-humanoid sweep``): per controller, the spread of accuracy
and time over many routes and noise seeds, and the runs that failed.

Pure: records in, numbers and text out. ``harness/sweep.py`` builds one
:class:`SweepRecord` per run from its bag and writes summary.json and summary.md. The
statistics of each metric (:data:`SUMMARY_METRICS`) are taken over the runs that reached
every goal; a run that did not (or that announced a goal whose true error exceeds the
tolerance) is listed with how it failed (``failure.py``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SweepRecord:
    """One run of a sweep, as the summary needs it.

    Attributes:
        run_id: ``<route>_s<seed>_<controller>``, the run's folder under ``runs/``.
        route: the route's scenario name (``sweep_r03``).
        seed: the noise seed.
        controller: ``cascade`` or ``pid``.
        goals: the route's goals in odom (m), driven to from the origin.
        reached: goals announced reached.
        max_final_error_m: the worst true final error of the reached goals (m).
        max_deviation_m: the largest cross-track deviation (m).
        total_time_s: from the first goal sent to the last one reached (s).
        time_ratio: ``total_time_s`` over the time-optimal bound.
        failure: how the run failed, None if it did not.
    """

    run_id: str
    route: str
    seed: int
    controller: str
    goals: tuple[tuple[float, float], ...]
    reached: int
    max_final_error_m: float | None
    max_deviation_m: float | None
    total_time_s: float | None
    time_ratio: float | None
    failure: str | None

    @property
    def completed(self) -> bool:
        """Every goal of the route was announced reached."""
        return bool(self.goals) and self.reached == len(self.goals)


@dataclass(frozen=True)
class Distribution:
    """Median, 95th percentile (linear interpolation) and worst (largest) of ``n`` values."""

    n: int
    median: float
    p95: float
    worst: float


def distribution(values: Sequence[float]) -> Distribution | None:
    """The distribution of ``values``; None when there are none.

    Example:
        >>> distribution([4.0, 1.0, 3.0, 2.0, 5.0])
        Distribution(n=5, median=3.0, p95=4.8, worst=5.0)
    """
    if not values:
        return None
    array = np.asarray(values, dtype=float)
    return Distribution(len(array), float(np.median(array)), float(np.percentile(array, 95)),
                        float(np.max(array)))


#: The metrics summarised per controller: (SweepRecord attribute, label, unit, scale from
#: the attribute's unit to the label's, decimals).
SUMMARY_METRICS: tuple[tuple[str, str, str, float, int], ...] = (
    ("max_final_error_m", "worst true final error", "mm", 1e3, 1),
    ("max_deviation_m", "max cross-track", "mm", 1e3, 1),
    ("total_time_s", "route time", "s", 1.0, 2),
    ("time_ratio", "time / bound", "", 1.0, 2),
)


@dataclass(frozen=True)
class ControllerSummary:
    """The runs of one controller.

    Attributes:
        controller: its name.
        runs: runs in the sweep.
        completed: runs that reached every goal.
        goals: goals over all runs.
        goals_reached: goals announced reached over all runs.
        stats: per :data:`SUMMARY_METRICS` attribute, its distribution over the completed
            runs (None if none has a value).
        failed: the runs that failed, in run order.
    """

    controller: str
    runs: int
    completed: int
    goals: int
    goals_reached: int
    stats: dict[str, Distribution | None]
    failed: list[SweepRecord]


def controller_summary(controller: str, records: Sequence[SweepRecord]) -> ControllerSummary:
    """The summary of ``controller``'s runs among ``records``."""
    own = [r for r in records if r.controller == controller]
    done = [r for r in own if r.completed]
    stats = {}
    for key, *_rest in SUMMARY_METRICS:
        values = [getattr(r, key) for r in done]
        stats[key] = distribution([float(v) for v in values if v is not None])
    return ControllerSummary(
        controller, len(own), len(done), sum(len(r.goals) for r in own),
        sum(r.reached for r in own), stats, [r for r in own if r.failure is not None])


def controller_summaries(records: Sequence[SweepRecord]) -> list[ControllerSummary]:
    """One summary per controller, in the order the controllers first appear."""
    return [controller_summary(c, records) for c in dict.fromkeys(r.controller for r in records)]


def summary_json(summaries: Sequence[ControllerSummary], records: Sequence[SweepRecord],
                 sweep: dict[str, Any]) -> dict[str, Any]:
    """summary.json: the sweep's options, each controller's summary and every run."""
    return {
        "sweep": sweep,
        "controllers": {
            s.controller: {
                "runs": s.runs, "completed": s.completed, "goals": s.goals,
                "goals_reached": s.goals_reached,
                "stats": {k: None if d is None else dataclasses.asdict(d)
                          for k, d in s.stats.items()},
                "failed": [{"run": r.run_id, "failure": r.failure} for r in s.failed],
            } for s in summaries
        },
        "runs": [{**dataclasses.asdict(r), "goals": [list(g) for g in r.goals],
                  "completed": r.completed} for r in records],
    }


def _spread(d: Distribution | None, scale: float, digits: int) -> str:
    if d is None:
        return "-"
    return " / ".join(f"{v * scale:.{digits}f}" for v in (d.median, d.p95, d.worst))


def summary_markdown(summaries: Sequence[ControllerSummary], intro: str) -> str:
    """summary.md: ``intro``, the table of every controller's spreads, the failed runs."""
    names = [s.controller for s in summaries]
    lines = [intro.rstrip(), "",
             "| metric | " + " | ".join(f"{n}: median / p95 / worst" for n in names) + " |",
             "| --- |" + " --- |" * len(names)]
    for key, label, unit, scale, digits in SUMMARY_METRICS:
        head = f"{label} [{unit}]" if unit else label
        lines.append(f"| {head} | " + " | ".join(
            _spread(s.stats[key], scale, digits) for s in summaries) + " |")
    lines.append("| goals reached | " + " | ".join(
        f"{s.goals_reached}/{s.goals}" for s in summaries) + " |")
    lines.append("| runs that reached every goal | " + " | ".join(
        f"{s.completed}/{s.runs}" for s in summaries) + " |")
    lines.append("| runs failed (false reaches included) | " + " | ".join(
        str(len(s.failed)) for s in summaries) + " |")
    failed = [r for s in summaries for r in s.failed]
    lines += ["", "## Failed runs", ""]
    if failed:
        lines += ["| run | failure |", "| --- | --- |"]
        lines += [f"| {r.run_id} | {r.failure} |" for r in failed]
    else:
        lines.append("None.")
    return "\n".join(lines) + "\n"
