"""sweep.png: the routes of a sweep on a map, and per controller the spread of its runs.

Four panels: the routes (each in its own colour, numbered at its last goal), and per
controller the worst true final error, the max cross-track deviation and the time over the
time-optimal bound of every run, as a box over the runs that reached every goal with each
run a dot in its route's colour (a red cross for a failed run).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from omni_humanoid_tools.analysis.sweep_summary import SweepRecord

DPI = 120
#: The distribution panels: (SweepRecord attribute, axis label, scale, y axis from 0).
PANELS = (
    ("max_final_error_m", "worst true final error per run [mm]", 1e3, True),
    ("max_deviation_m", "max cross-track deviation per run [mm]", 1e3, True),
    ("time_ratio", "route time / time-optimal bound", 1.0, False),
)

Color = tuple[float, float, float, float]
#: A horizontal reference line: (value on the panel's axis, legend label, colour).
Reference = tuple[float, str, str]


def _route_colors(routes: Sequence[str]) -> dict[str, Color]:
    cmap = colormaps["tab20" if len(routes) > 10 else "tab10"]
    return {route: cmap(i % cmap.N) for i, route in enumerate(routes)}


def _route_map(ax: Axes, records: Sequence[SweepRecord], colors: dict[str, Color],
               box_m: float) -> None:
    seen: dict[str, tuple[tuple[float, float], ...]] = {}
    for r in records:
        seen.setdefault(r.route, r.goals)
    for route, goals in seen.items():
        xs, ys = [0.0, *(g[0] for g in goals)], [0.0, *(g[1] for g in goals)]
        ax.plot(xs, ys, "-o", color=colors[route], markersize=3, linewidth=1.2)
        ax.annotate(route.rsplit("_r", 1)[-1], (xs[-1], ys[-1]), textcoords="offset points",
                    xytext=(4, 4), color=colors[route], fontsize=8, fontweight="bold")
    ax.plot([0.0], [0.0], "k*", markersize=10, label="start (0, 0)")
    ax.plot([-box_m, box_m, box_m, -box_m, -box_m], [-box_m, -box_m, box_m, box_m, -box_m],
            color="0.6", linestyle="--", linewidth=0.8, label=f"±{box_m:g} m")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"the {len(seen)} routes (numbered at the last goal)")
    ax.legend(loc="lower right", fontsize=8)


def _spread(ax: Axes, records: Sequence[SweepRecord], controllers: Sequence[str],
            routes: Sequence[str], colors: dict[str, Color], key: str,
            label: str, scale: float, from_zero: bool, reference: Reference | None) -> None:
    for i, controller in enumerate(controllers):
        own = [r for r in records if r.controller == controller and getattr(r, key) is not None]
        done = [getattr(r, key) * scale for r in own if r.completed]
        if done:
            ax.boxplot([done], positions=[i], widths=0.5, showfliers=False,
                       medianprops={"color": "black"})
        for r in own:
            # Spread the dots by route, so that each route's runs stand side by side.
            offset = 0.36 * (routes.index(r.route) / max(len(routes) - 1, 1) - 0.5)
            value = getattr(r, key) * scale
            if r.failure is None:
                ax.plot(i + offset, value, "o", color=colors[r.route], markersize=4,
                        alpha=0.85)
            else:
                ax.plot(i + offset, value, "x", color="tab:red", markersize=7, mew=2)
    if reference is not None:
        value, text, color = reference
        ax.axhline(value, color=color, linestyle="--", linewidth=1, label=text)
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xticks(range(len(controllers)), controllers)
    ax.set_xlim(-0.6, len(controllers) - 0.4)
    if from_zero:
        ax.set_ylim(bottom=0.0)
    ax.set_ylabel(label)
    ax.grid(axis="y", alpha=0.3)


def sweep_figure(records: Sequence[SweepRecord], path: Path, *, tolerance_m: float | None,
                 box_m: float) -> Path:
    """Write sweep.png of ``records`` to ``path``; the tolerance is drawn on the error panel.

    Args:
        records: every run of the sweep.
        path: the PNG to write.
        tolerance_m: the routes' goal tolerance (m), or None to draw none.
        box_m: half the side of the square the routes were drawn in (m).
    """
    fig = Figure(figsize=(12.0, 9.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    routes = list(dict.fromkeys(r.route for r in records))
    controllers = list(dict.fromkeys(r.controller for r in records))
    colors = _route_colors(routes)
    _route_map(axes[0][0], records, colors, box_m)
    references: dict[str, Reference] = {"time_ratio": (1.0, "the bound", "0.4")}
    if tolerance_m is not None:
        references["max_final_error_m"] = (tolerance_m * 1e3,
                                           f"tolerance {tolerance_m * 1e3:g} mm", "tab:red")
    for ax, (key, label, scale, from_zero) in zip((axes[0][1], axes[1][0], axes[1][1]),
                                                  PANELS, strict=True):
        _spread(ax, records, controllers, routes, colors, key, label, scale, from_zero,
                references.get(key))
    seeds = len({r.seed for r in records})
    fig.suptitle(f"sweep: {len(routes)} routes x {seeds} noise seeds x "
                 f"{', '.join(controllers)} ({len(records)} runs; box: the runs that reached "
                 "every goal; red x: a failed run)")
    fig.savefig(path, dpi=DPI)
    return path
