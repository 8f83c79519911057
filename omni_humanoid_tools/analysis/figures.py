"""The analysis figures (matplotlib's object API with the Agg canvas: no display needed).

Figs 10-13 follow the paper's (path, displacement, velocity, acceleration); two more show the
observer's error against ground truth and the loops' timing. Time axes start at the first
goal (s of sim time).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_ros.topics import ACCEL_REF, REFERENCE, VELOCITY_REF
from omni_humanoid_tools.analysis.observer_metrics import observer_errors
from omni_humanoid_tools.analysis.run_data import Reference, RunData
from omni_humanoid_tools.analysis.timeline import GoalRecord, goal_timeline, segments

FIGURE_NAMES = (
    "fig10_path.png", "fig11_displacement.png", "fig12_velocity.png",
    "fig13_acceleration.png", "observer_vs_truth.png", "loop_timing.png",
)
DPI = 120


def _figure(
    rows: int = 1, height: float = 4.0, *, sharex: bool = True
) -> tuple[Figure, list[Axes]]:
    """A figure of ``rows`` stacked axes, each ``height`` inches tall, on an Agg canvas."""
    fig = Figure(figsize=(7.5, height * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, squeeze=False, sharex=sharex and rows > 1)
    return fig, [ax for row in axes for ax in row]


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def _mark_goals(ax: Axes, goals: Sequence[GoalRecord], color: str = "tab:red") -> None:
    if not goals:
        return
    ax.scatter([g.x for g in goals], [g.y for g in goals], marker="x", s=60,
               color=color, zorder=5, label="goals")
    for goal in goals:
        ax.annotate(str(goal.index), (goal.x, goal.y), textcoords="offset points",
                    xytext=(6, 6), color=color, fontweight="bold")


def _frontiers(axes: Sequence[Axes], goals: Sequence[GoalRecord], t0: float) -> None:
    """Vertical lines at each goal's reach time: the frontiers between segments."""
    reached = [g for g in goals if g.reached_s is not None]
    for ax in axes:
        for k, goal in enumerate(reached):
            ax.axvline(float(goal.reached_s or 0.0) - t0, color="0.5", linestyle=":",
                       label="goal reached" if k == 0 else None)


def _empty(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
    ax.set_axis_off()


def path_figure(run: RunData, goals: Sequence[GoalRecord], path: Path) -> Path:
    """Fig. 10: x-y path of ground truth and observer, goals numbered, equal aspect."""
    fig, (ax,) = _figure(height=6.0)
    truth = run.truth
    ax.plot(truth.x_m, truth.y_m, color="tab:blue", label="ground truth")
    if run.observer is not None:
        ax.plot(run.observer.x_m, run.observer.y_m, color="tab:orange", linestyle="--",
                label="observer")
    ax.plot(truth.x_m[:1], truth.y_m[:1], "o", color="tab:green", label="start")
    for seg in segments(run, goals):
        ax.plot([seg.start_xy[0], seg.goal.x], [seg.start_xy[1], seg.goal.y],
                color="0.6", linewidth=0.8, linestyle=":")
    _mark_goals(ax, goals)
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.08)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Fig. 10 - path ({run.name})")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    return _save(fig, path)


def displacement_figure(run: RunData, goals: Sequence[GoalRecord], t0: float, path: Path) -> Path:
    """Fig. 11: x, y and distance to the current goal against time, with the frontiers."""
    fig, axes = _figure(3, height=2.6)
    truth = run.truth
    t = truth.t_s - t0
    axes[0].plot(t, truth.x_m, label="x (ground truth)")
    axes[1].plot(t, truth.y_m, label="y (ground truth)", color="tab:purple")
    for seg in segments(run, goals):
        mask = truth.window(seg.t0_s, seg.t1_s)
        distance = np.hypot(truth.x_m[mask] - seg.goal.x, truth.y_m[mask] - seg.goal.y)
        axes[2].plot(t[mask], distance, label=f"to goal {seg.goal.index}")
    for k, goal in enumerate(goals):
        label = "goal coordinates" if k == 0 else None
        axes[0].axhline(goal.x, color="tab:red", linewidth=0.6, alpha=0.5, label=label)
        axes[1].axhline(goal.y, color="tab:red", linewidth=0.6, alpha=0.5, label=label)
    _frontiers(axes, goals, t0)
    return _finish_time_panels(fig, axes, ("x [m]", "y [m]", "distance to goal [m]"),
                               f"Fig. 11 - displacement ({run.name})", path)


def _finish_time_panels(fig: Figure, axes: Sequence[Axes], ylabels: Sequence[str],
                        title: str, path: Path) -> Path:
    """Label, grid and legend stacked panels against time since the first goal; save."""
    for ax, label in zip(axes, ylabels, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time since first goal [s]")
    axes[0].set_title(title)
    return _save(fig, path)


def _truth_and_reference_figure(
    run: RunData, goals: Sequence[GoalRecord], t0: float, path: Path, *,
    truth: tuple[FloatArray, FloatArray, FloatArray], truth_note: str,
    references: Sequence[tuple[Reference | None, str]], quantity: str, unit: str, title: str,
    mean_samples: int = 0,
) -> Path:
    """Two panels (x, y): a ground-truth series (t, x, y) and the (reference, topic) pairs
    that were recorded; with ``mean_samples``, also the series' centred moving mean over
    that many samples (the rollers make a differentiated signal noisy)."""
    fig, axes = _figure(2, height=3.0)
    t, *values = truth
    for ax, axis, series in zip(axes, "xy", values, strict=True):
        ax.plot(t - t0, series, label=f"{quantity}{axis} ground truth{truth_note}",
                alpha=0.5 if mean_samples else 1.0)
        if mean_samples and len(series) >= mean_samples:
            mean = np.convolve(series, np.ones(mean_samples) / mean_samples, mode="same")
            ax.plot(t - t0, mean, color="black", linewidth=1.0,
                    label=f"{quantity}{axis} ground truth, mean of {mean_samples} samples")
        for (reference, topic), style in zip(references, ("--", "-"), strict=False):
            if reference is not None:
                ax.plot(reference.t_s - t0, reference.x if axis == "x" else reference.y,
                        linestyle=style, label=f"{quantity}{axis} reference ({topic})")
    _frontiers(axes, goals, t0)
    return _finish_time_panels(fig, axes, [f"{quantity}{axis} [{unit}]" for axis in "xy"],
                               f"{title} ({run.name})", path)


#: Fig. 13's moving mean of the differentiated ground truth: 10 samples, 40 ms at 250 Hz.
ACCELERATION_MEAN_SAMPLES = 10


def velocity_figure(run: RunData, goals: Sequence[GoalRecord], t0: float, path: Path) -> Path:
    """Fig. 12: vx, vy of ground truth (world frame) and the commanded velocity_ref."""
    truth = run.truth
    return _truth_and_reference_figure(
        run, goals, t0, path, truth=(truth.t_s, truth.vx_mps, truth.vy_mps), truth_note="",
        references=[(run.velocity_ref, VELOCITY_REF.name)], quantity="v", unit="m/s",
        title="Fig. 12 - velocity in odom")


def acceleration_figure(run: RunData, goals: Sequence[GoalRecord], t0: float, path: Path) -> Path:
    """Fig. 13: ax, ay from the ground-truth velocity derivative, the accel_ref reference
    and, with ``reference_trajectory``, the time-optimal reference's acceleration."""
    return _truth_and_reference_figure(
        run, goals, t0, path, truth=run.truth.acceleration(), truth_note=" (d/dt v)",
        references=[(run.accel_ref, ACCEL_REF.name), (run.reference_accel, REFERENCE.name)],
        quantity="a", unit="m/s²", mean_samples=ACCELERATION_MEAN_SAMPLES,
        title="Fig. 13 - acceleration in odom")


def observer_figure(run: RunData, t0: float, path: Path) -> Path:
    """Observer minus ground truth: x and y (mm) and yaw (deg) against time."""
    errors = observer_errors(run)
    if errors is None:
        fig, (ax,) = _figure()
        _empty(ax, "no /observer/odom samples in this bag")
        ax.set_title(f"observer vs truth ({run.name})")
        return _save(fig, path)
    fig, axes = _figure(3, height=2.4)
    series = ((errors.x_m * 1e3, "x error [mm]"), (errors.y_m * 1e3, "y error [mm]"),
              (np.degrees(errors.yaw_rad), "yaw error [deg]"))
    for ax, (values, label) in zip(axes, series, strict=True):
        ax.plot(errors.t_s - t0, values, label=label.split(" [")[0])
        ax.axhline(0.0, color="0.5", linewidth=0.6)
    return _finish_time_panels(fig, axes, [label for _, label in series],
                               f"observer - ground truth ({run.name})", path)


def loop_timing_figure(run: RunData, loops: dict[str, dict[str, Any]], path: Path) -> Path:
    """Per loop: histogram of output periods (ms), nominal period marked."""
    if not loops:
        fig, (ax,) = _figure()
        _empty(ax, "no loop output in this bag")
        ax.set_title(f"loop timing ({run.name})")
        return _save(fig, path)
    fig, axes = _figure(len(loops), height=2.4, sharex=False)
    for ax, (node, info) in zip(axes, loops.items(), strict=True):
        stamps = np.sort(run.loop_stamps_s.get(info["output_topic"], np.empty(0)))
        periods_ms = np.round(np.diff(stamps) * 1e3, 4)  # 0.1 us: below stamp float noise
        if len(periods_ms):
            ax.hist(periods_ms, bins=50, color="tab:blue", alpha=0.8, label="periods")
        rate = info["configured_rate_hz"]
        if rate:
            ax.axvline(1e3 / rate, color="tab:red", linestyle="--",
                       label=f"nominal {1e3 / rate:.3g} ms")
        achieved = info["achieved_rate_hz"]
        jitter = info["jitter_p99_ms"]
        ax.set_title(
            f"{node} ({info['output_topic']}): achieved "
            + ("n/a" if achieved is None else f"{achieved:.2f} Hz")
            + ", jitter p99 " + ("n/a" if jitter is None else f"{jitter:.3f} ms"),
            fontsize="medium",
        )
        ax.set_ylabel("count")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small")
        ax.set_xlabel("period between output stamps [ms]")
        ax.ticklabel_format(axis="x", useOffset=False)
    return _save(fig, path)


def write_figures(run: RunData, metrics: dict[str, Any], out_dir: Path) -> list[Path]:
    """Write every figure of :data:`FIGURE_NAMES` into ``out_dir`` (created if needed)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    goals = goal_timeline(run.events)
    t0 = float(metrics["start_time_s"])
    return [
        path_figure(run, goals, out_dir / FIGURE_NAMES[0]),
        displacement_figure(run, goals, t0, out_dir / FIGURE_NAMES[1]),
        velocity_figure(run, goals, t0, out_dir / FIGURE_NAMES[2]),
        acceleration_figure(run, goals, t0, out_dir / FIGURE_NAMES[3]),
        observer_figure(run, t0, out_dir / FIGURE_NAMES[4]),
        loop_timing_figure(run, metrics["loops"], out_dir / FIGURE_NAMES[5]),
    ]


def overlay_figure(runs: Sequence[tuple[str, RunData]], path: Path) -> Path:
    """Every run's ground-truth path on one plot, with the goals of each run marked."""
    fig, (ax,) = _figure(height=6.0)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
    seen_goals: list[tuple[float, float]] = []
    for k, (label, run) in enumerate(runs):
        color = colors[k % len(colors)]
        ax.plot(run.truth.x_m, run.truth.y_m, color=color, label=label)
        # Where it ended: visible also for a run that hardly moved.
        ax.plot(run.truth.x_m[-1:], run.truth.y_m[-1:], "o", color=color, markersize=5)
        goals = [g for g in goal_timeline(run.events)
                 if (g.x, g.y) not in seen_goals]
        seen_goals += [(g.x, g.y) for g in goals]
        _mark_goals(ax, goals, color="tab:red")
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), loc="upper right")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("paths (ground truth; o: where each run ended)")
    ax.grid(True, alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    return _save(fig, path)


def odometry_tracks_figure(tracks: Sequence[dict[str, Any]], path: Path) -> Path:
    """The lateral odometry error along ``bench odometry``'s long tracks.

    ``tracks`` are :func:`omni_humanoid_sim.odometry_results.track_result` dicts (with their
    ``samples``): one color per direction, the gains-only odometry solid, the corrected
    one dashed and the roller-phase one dotted.
    """
    fig, (ax,) = _figure(height=4.5)
    for k, track in enumerate(tracks):
        rows = np.asarray(track["samples"], dtype=np.float64)
        direction = f"{track['direction_deg']:g} deg"
        ax.plot(rows[:, 0], rows[:, 1], color=f"C{k}", label=f"{direction}, gains only")
        ax.plot(rows[:, 0], rows[:, 2], color=f"C{k}", linestyle="--",
                label=f"{direction}, with the table")
        ax.plot(rows[:, 0], rows[:, 3], color=f"C{k}", linestyle=":",
                label=f"{direction}, roller phase")
    ax.axhline(0.0, color="0.5", linewidth=0.8)
    ax.set_xlabel("true distance along the track [m]")
    ax.set_ylabel("odometry - truth, across the track [mm]")
    ax.set_title("lateral odometry error on long straight moves (bench odometry)")
    ax.legend(ncol=3, fontsize="x-small")
    ax.grid(True, alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    return _save(fig, path)
