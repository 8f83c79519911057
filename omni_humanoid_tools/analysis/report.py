"""``omni-humanoid analyze``: metrics.json, figures and the summary of a bag.

Every key of metrics.json is listed, with its unit, in docs/recording.md (generated from
the four metric tables, which :mod:`omni_humanoid_tools.analysis.metrics` composes).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from omni_humanoid_tools.analysis.figures import write_figures
from omni_humanoid_tools.analysis.goal_metrics import GOAL, GOAL_METRICS
from omni_humanoid_tools.analysis.loop_metrics import LOOP, LOOP_METRICS
from omni_humanoid_tools.analysis.metric import Metric, value_text
from omni_humanoid_tools.analysis.metrics import RUN, RUN_METRICS, compute_metrics
from omni_humanoid_tools.analysis.observer_metrics import OBSERVER, OBSERVER_METRICS
from omni_humanoid_tools.analysis.run_data import load_run

METRICS_FILE = "metrics.json"
FIGURES_DIR = "figures"


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and non-finite floats as None."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def analyze(bag_dir: str | Path) -> dict[str, Any]:
    """Compute a bag's metrics; write ``metrics.json`` and ``figures/*.png`` into it.

    Args:
        bag_dir: a bag directory (a bare ``.mcap`` file: outputs go next to it).

    Returns:
        The metrics, as written to metrics.json.

    Raises:
        NotABagError: not a readable bag (an unfinished one needs ``recover`` first).
        BagInputError: no ground truth in the bag.
    """
    path = Path(bag_dir)
    out_dir = path if path.is_dir() else path.parent
    run = load_run(path)
    metrics = json_ready(compute_metrics(run))
    (out_dir / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    write_figures(run, metrics, out_dir / FIGURES_DIR)
    return metrics


def format_metrics(metrics: dict[str, Any]) -> str:
    """A short human summary of :func:`compute_metrics` output."""

    def run(key: str, digits: int = 3) -> str:
        return value_text(RUN[key], metrics[key], digits=digits)

    lines = [f"{metrics['bag']}: {metrics['reached_count']}/{metrics['goal_count']} goals "
             f"reached, total time {run('total_time_s', 2)}",
             *([f"  WARNING: {metrics['truth_missing_samples']} ground-truth samples are "
                f"missing (the longest gap {metrics['truth_longest_gap_s']:.3f} s): the "
                "recorder lost messages, and the metrics near the gaps are unreliable"]
               if metrics["truth_missing_samples"] else []),
             f"  time-optimal bound {run('time_optimal_bound_s', 2)} (limits from "
             f"{metrics['bound_limits_source'] or 'n/a'}), time / bound "
             f"{run('time_ratio', 2)}"]
    for goal in metrics["goals"]:
        state = "reached" if goal["reached"] else ("cancelled" if goal["cancelled"] else "NOT")
        lines.append(
            f"  goal {goal['index']} ({goal['x_m']:.2f}, {goal['y_m']:.2f}) {state}: "
            f"t {value_text(GOAL['time_s'], goal['time_s'], digits=2)}, final error "
            f"{value_text(GOAL['final_error_m'], goal['final_error_m'], digits=3)}, max dev "
            f"{value_text(GOAL['max_deviation_m'], goal['max_deviation_m'], digits=3)}")
    lines.append(f"  peak speed {run('peak_speed_mps')}, "
                 f"peak accel {run('peak_acceleration_mps2')}")
    obs = metrics["observer"]
    if obs is not None:
        lines.append(
            "  observer RMS position error "
            f"{value_text(OBSERVER['position_rms_m'], obs['position_rms_m'], digits=4)}, yaw "
            f"{value_text(OBSERVER['yaw_rms_rad'], obs['yaw_rms_rad'], digits=4)}")
    for node, loop in metrics["loops"].items():
        configured = loop["configured_rate_hz"]
        lines.append(
            f"  {node}: configured {'n/a' if configured is None else f'{configured:g} Hz'}, "
            f"achieved {value_text(LOOP['achieved_rate_hz'], loop['achieved_rate_hz'], digits=2)}"
            f", jitter p99 {value_text(LOOP['jitter_p99_ms'], loop['jitter_p99_ms'], digits=3)}")
    return "\n".join(lines)


def metrics_markdown() -> str:
    """The metrics.json table of docs/recording.md, from the four tables."""
    rows = ["| key | unit | meaning |", "| --- | --- | --- |"]
    sections: tuple[tuple[str, str, Sequence[Metric[Any]]], ...] = (
        ("", "", RUN_METRICS),
        ("goals[].", "one entry per goal, in the order they were queued", GOAL_METRICS),
        ("observer.", "null without `/observer/odom`; else, for each observer sample "
         "against the ground-truth sample nearest in time, from `start_time_s` to the last "
         "reach when every goal was reached (so a lockstep run repeats it exactly; the whole "
         "record otherwise)", OBSERVER_METRICS),
        ("loops.<node>.", "per loop node that reported in `/diagnostics` (else that left "
         "output)", LOOP_METRICS),
    )
    for prefix, intro, table in sections:
        if prefix:
            rows.append(f"| `{prefix.rstrip('.')}` | | {intro}: |")
        rows += [f"| `{prefix}{m.key}` | {m.unit} | {m.meaning} |" for m in table]
    return "\n".join(rows)
