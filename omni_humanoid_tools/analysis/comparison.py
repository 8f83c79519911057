"""Side-by-side metrics of several bags (e.g. cascade against pid) and an overlay figure.

:func:`compare` computes each bag's metrics in memory (nothing is written into the bags) and
labels each column by the bag's ``controller`` custom data, else its directory name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omni_humanoid_tools.analysis.run_data import RunData, compute_metrics, load_run
from omni_humanoid_tools.errors import BagInputError


@dataclass(frozen=True)
class ComparisonTable:
    """Rows of formatted values, one column per bag."""

    columns: list[str]
    rows: list[tuple[str, list[str]]]
    metrics: list[dict[str, Any]]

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


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _labels(runs: Sequence[RunData]) -> list[str]:
    labels = [run.controller or run.name for run in runs]
    return [
        f"{label} ({run.name})" if labels.count(label) > 1 else label
        for label, run in zip(labels, runs, strict=True)
    ]


def comparison_rows(metrics: Sequence[dict[str, Any]]) -> list[tuple[str, list[str]]]:
    """The table rows for the metrics of each bag (one value per bag and row)."""
    goal_count = max((m["goal_count"] for m in metrics), default=0)
    rows: list[tuple[str, list[str]]] = [
        ("goals reached", [f"{m['reached_count']}/{m['goal_count']}" for m in metrics]),
    ]
    for k in range(goal_count):
        values = []
        for m in metrics:
            goal = m["goals"][k] if k < len(m["goals"]) else None
            values.append(_fmt(goal["final_error_m"] if goal else None))
        rows.append((f"final error goal {k + 1} [m]", values))

    def row(label: str, getter: Any, digits: int = 4) -> tuple[str, list[str]]:
        return label, [_fmt(getter(m), digits) for m in metrics]

    def observer(key: str) -> Any:
        return lambda m: (m["observer"] or {}).get(key)

    rows += [
        row("max final error [m]", lambda m: m["max_final_error_m"]),
        row("max cross-track deviation [m]", lambda m: m["max_deviation_m"]),
        row("RMS cross-track deviation [m]", lambda m: m["rms_deviation_m"]),
        row("time to finish [s]", lambda m: m["total_time_s"], 2),
        row("peak speed [m/s]", lambda m: m["peak_speed_mps"], 3),
        row("peak acceleration [m/s^2]", lambda m: m["peak_acceleration_mps2"], 3),
        row("max wheel command [rad/s]", lambda m: m["max_wheel_cmd_radps"], 3),
        row("observer RMS position error [m]", observer("position_rms_m")),
        row("observer RMS yaw error [rad]", observer("yaw_rms_rad")),
    ]
    return rows


def compare(bag_dirs: Sequence[str | Path], *, out: Path | None = None) -> ComparisonTable:
    """Compare bags side by side; optionally write an overlay of their paths to ``out``.

    Raises:
        BagInputError: no bags given, or a bag is unreadable or has no ground truth.
    """
    if not bag_dirs:
        raise BagInputError("compare needs at least one bag directory")
    runs = [load_run(path) for path in bag_dirs]
    metrics = [compute_metrics(run) for run in runs]
    labels = _labels(runs)
    if out is not None:
        from omni_humanoid_tools.analysis.figures import overlay_figure

        overlay_figure(list(zip(labels, runs, strict=True)), Path(out))
    return ComparisonTable(labels, comparison_rows(metrics), metrics)
