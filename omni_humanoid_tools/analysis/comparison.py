"""Side-by-side metrics of several bags (e.g. cascade against pid) and an overlay figure.

:func:`compare` computes each bag's metrics in memory (nothing is written into the bags) and
labels each column by the bag's ``controller`` custom data, else its directory name. The
same comparison renders as plain text (one column per bag) or as Markdown (one row per
run, with how each failed run failed: ``failure.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omni_humanoid_tools.analysis.failure import classify_failure, run_envelope
from omni_humanoid_tools.analysis.figures import overlay_figure
from omni_humanoid_tools.analysis.goal_metrics import GOAL
from omni_humanoid_tools.analysis.metric import Metric, value_text
from omni_humanoid_tools.analysis.metrics import RUN_METRICS, compute_metrics
from omni_humanoid_tools.analysis.observer_metrics import OBSERVER_METRICS
from omni_humanoid_tools.analysis.run_data import RunData, load_run
from omni_humanoid_tools.errors import BagInputError

#: The Markdown table's value columns: (header, the value from a run's metrics, scale from
#: the metric's unit to the header's, decimals).
MARKDOWN_COLUMNS: tuple[tuple[str, Callable[[dict[str, Any]], Any], float, int], ...] = (
    ("worst true final error [mm]", lambda m: m.get("max_final_error_m"), 1e3, 1),
    ("max cross-track [mm]", lambda m: m.get("max_deviation_m"), 1e3, 1),
    ("RMS cross-track [mm]", lambda m: m.get("rms_deviation_m"), 1e3, 1),
    ("max heading deviation [deg]", lambda m: m.get("max_heading_deviation_rad"),
     180.0 / math.pi, 2),
    ("route time [s]", lambda m: m.get("total_time_s"), 1.0, 2),
    ("peak wheel command [rad/s]", lambda m: m.get("max_wheel_cmd_radps"), 1.0, 2),
    ("observer RMS position error [mm]",
     lambda m: (m.get("observer") or {}).get("position_rms_m"), 1e3, 1),
)


def _number(value: Any, scale: float, digits: int) -> str:
    """``value * scale`` with ``digits`` decimals; ``-`` for a missing or non-finite value."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return "-"
    return f"{value * scale:.{digits}f}"


def _markdown_cell(text: str) -> str:
    return text.replace("|", "\\|")


@dataclass(frozen=True)
class ComparisonTable:
    """Rows of formatted values, one column per bag, and how each bag's run failed."""

    columns: list[str]
    rows: list[tuple[str, list[str]]]
    metrics: list[dict[str, Any]]
    failures: list[str | None]

    def markdown(self) -> str:
        """The comparison as a Markdown table, one row per run (``-``: no value)."""
        header = ["run", "goals reached", *(c[0] for c in MARKDOWN_COLUMNS), "failure"]
        lines = ["| " + " | ".join(header) + " |",
                 "| --- |" + " ---: |" * (len(header) - 2) + " --- |"]
        for label, m, failure in zip(self.columns, self.metrics, self.failures, strict=True):
            cells = [label, f"{m.get('reached_count', 0)}/{m.get('goal_count', 0)}",
                     *(_number(value(m), scale, digits)
                       for _header, value, scale, digits in MARKDOWN_COLUMNS),
                     failure or "none"]
            lines.append("| " + " | ".join(_markdown_cell(c) for c in cells) + " |")
        return "\n".join(lines)

    def render(self) -> str:
        """The table as aligned plain text."""
        header = ["metric", *self.columns]
        body = [[name, *values] for name, values in self.rows]
        widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]

        def line(cells: Sequence[str]) -> str:
            first = cells[0].ljust(widths[0])
            rest = (cell.rjust(width) for cell, width in zip(cells[1:], widths[1:], strict=True))
            return "  ".join([first, *rest])

        rule = "  ".join("-" * w for w in widths)
        return "\n".join([line(header), rule, *(line(row) for row in body)])


def _labels(runs: Sequence[RunData]) -> list[str]:
    """Each run's controller; where that repeats, with the scenario's name when those
    differ (e.g. the ablation files), else with the bag's."""
    labels = [run.controller or run.name for run in runs]
    scenarios = [run.scenario for run in runs]
    distinct = all(scenarios) and len(set(scenarios)) == len(scenarios)
    return [
        (f"{label} {run.scenario}" if distinct else f"{label} ({run.name})")
        if labels.count(label) > 1 else label
        for label, run in zip(labels, runs, strict=True)
    ]


def comparison_rows(metrics: Sequence[dict[str, Any]]) -> list[tuple[str, list[str]]]:
    """The table rows for the metrics of each bag (one value per bag and row).

    The rows are the metrics of the metric tables that carry a label, in table order:
    per goal the final error, then the run's, then the observer's.
    """
    goal_count = max((m["goal_count"] for m in metrics), default=0)
    rows: list[tuple[str, list[str]]] = [
        ("goals reached", [f"{m['reached_count']}/{m['goal_count']}" for m in metrics]),
    ]
    final_error = GOAL["final_error_m"]
    for k in range(goal_count):
        values = []
        for m in metrics:
            goal = m["goals"][k] if k < len(m["goals"]) else None
            values.append(_cell(final_error, goal["final_error_m"] if goal else None))
        rows.append((f"{final_error.label.format(index=k + 1)} [{final_error.unit}]", values))
    for metric in RUN_METRICS:
        if metric.label:
            rows.append((_label(metric), [_cell(metric, m[metric.key]) for m in metrics]))
    for observer_metric in OBSERVER_METRICS:
        if observer_metric.label:
            rows.append((_label(observer_metric), [
                _cell(observer_metric, (m["observer"] or {}).get(observer_metric.key))
                for m in metrics]))
    return rows


def _label(metric: Metric[Any]) -> str:
    return f"{metric.label} [{metric.unit}]" if metric.unit else metric.label


def _cell(metric: Metric[Any], value: Any) -> str:
    return "-" if value is None else value_text(metric, value, unit=False)


def compare(bag_dirs: Sequence[str | Path], *, out: Path | None = None) -> ComparisonTable:
    """Compare bags side by side; optionally write an overlay of their paths to ``out``.

    Raises:
        BagInputError: no bags given, or a bag is unreadable or has no ground truth.
    """
    if not bag_dirs:
        raise BagInputError("compare needs at least one bag directory")
    runs = [load_run(path) for path in bag_dirs]
    metrics = [compute_metrics(run) for run in runs]
    failures = [classify_failure(m, run_envelope(run, path))
                for m, run, path in zip(metrics, runs, bag_dirs, strict=True)]
    labels = _labels(runs)
    if out is not None:
        overlay_figure(list(zip(labels, runs, strict=True)), Path(out))
    return ComparisonTable(labels, comparison_rows(metrics), metrics, failures)
