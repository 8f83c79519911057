"""What the moves of ``omni-humanoid bench odometry`` measured: residuals and summaries.

Pure arithmetic on :class:`~omni_humanoid_sim.calibrate.Move` and the runs of
:mod:`omni_humanoid_sim.odometry_moves`, as JSON-able dicts (no physics);
:mod:`omni_humanoid_sim.odometry_check` says what the check measures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_sim.calibrate import Move
from omni_humanoid_sim.odometry_moves import Route, RouteRun, Track


def _gain(true_xy: np.ndarray, odometry_xy: np.ndarray) -> complex:
    return complex(*true_xy) / complex(*odometry_xy)


def _residual(true_xy: np.ndarray, odometry_xy: np.ndarray) -> dict[str, float]:
    gain = _gain(true_xy, odometry_xy)
    error = float(np.hypot(*(odometry_xy - true_xy)) / np.hypot(*true_xy))
    return {"scale_error_pct": round(100.0 * (abs(gain) - 1.0), 6),
            "rotation_deg": round(math.degrees(math.atan2(gain.imag, gain.real)), 6),
            "error_pct": round(100.0 * error, 6)}


def direction_result(direction_deg: float, move: Move,
                     correction: OdometryCorrection) -> dict[str, Any]:
    """The residuals of one straight move in body direction ``direction_deg``.

    A residual is the true over the odometric translation, ``g = scale exp(i rotation)``,
    as a scale error ``100 (scale - 1)`` (%), a rotation (deg, counter-clockwise from the
    odometry to the truth) and the position error over the distance (%). The gains-only
    ``g`` is a fresh measurement of the table's entry for the direction, in the table's
    form; ``table`` is the table's gain there (the shipped row, or the interpolation
    between rows) and ``measured_minus_table`` the difference of the two (scale in %
    points, rotation in deg).

    Args:
        direction_deg: the commanded body direction of travel (deg).
        move: the move, in the start frame (the body frame: the heading was held).
        correction: the table the corrected odometry used.

    Returns:
        A JSON-able dict.
    """
    fresh = _gain(move.true_xy_m, move.odometry_xy_m)
    table = correction.gain(math.radians(direction_deg))
    fresh_rotation = math.degrees(math.atan2(fresh.imag, fresh.real))
    table_rotation = math.degrees(math.atan2(table.imag, table.real))
    return {
        "direction_deg": direction_deg,
        "distance_m": round(float(np.hypot(*move.true_xy_m)), 6),
        "gains_only": _residual(move.true_xy_m, move.odometry_xy_m),
        "with_table": _residual(move.true_xy_m, move.corrected_xy_m),
        "table": {"scale": round(abs(table), 7), "rotation_deg": round(table_rotation, 6)},
        "measured_minus_table": {
            "scale_pct": round(100.0 * (abs(fresh) - abs(table)), 6),
            "rotation_deg": round(fresh_rotation - table_rotation, 6),
        },
    }


def route_result(route: Route, run: RouteRun) -> dict[str, Any]:
    """The final and largest position errors of one route.

    The distance travelled is the length of the true polyline through the corners.

    Returns:
        A JSON-able dict: the route, its distance (m), and for the gains-only and the
        corrected odometry the final and largest error in mm and in % of the distance.
    """
    corners = np.array([np.zeros(2)] + [corner.true_xy_m for corner in run.corners])
    distance = float(np.sum(np.hypot(*np.diff(corners, axis=0).T)))
    end = run.corners[-1]

    def errors(odometry_xy: np.ndarray, max_error_m: float) -> dict[str, float]:
        final = float(np.hypot(*(odometry_xy - end.true_xy_m)))
        return {"final_error_mm": round(1e3 * final, 4),
                "final_error_pct": round(100.0 * final / distance, 6),
                "max_error_mm": round(1e3 * max_error_m, 4),
                "max_error_pct": round(100.0 * max_error_m / distance, 6)}

    return {
        "start_yaw_deg": round(math.degrees(route.start_yaw_rad), 4),
        "segments_deg_m": [[round(math.degrees(d), 4), round(length, 4)]
                           for d, length in zip(route.directions_rad, route.lengths_m,
                                                strict=True)],
        "distance_m": round(distance, 6),
        "gains_only": errors(end.odometry_xy_m, run.max_error_gains_only_m),
        "with_table": errors(end.corrected_xy_m, run.max_error_with_table_m),
    }


def track_result(direction_deg: float, track: Track) -> dict[str, Any]:
    """What a direction table can and cannot hold of one long track's lateral error.

    For each odometry (gains only, with the table, through :class:`RollerPhaseForward`
    without a table): the lateral error at the end, its
    smallest and largest value on the way (mm); ``rotation_deg``, the rotation a table
    row would hold (the least-squares line through the origin of lateral error against
    distance, as the rotation from the odometry to the truth, like
    :func:`direction_result`'s); and ``off_line_mm``, the largest distance of the error
    from that line: the part no direction table can remove.

    Returns:
        A JSON-able dict, with the samples as ``[distance m, gains only mm, with table
        mm, roller phase mm]`` rows for a figure.

    Raises:
        ValueError: for fewer than two samples or distances that do not increase.
    """
    d = np.asarray(track.distance_m, dtype=np.float64)
    if d.size < 2 or np.any(np.diff(d) <= 0.0):
        raise ValueError(f"a track needs two or more increasing distances, got {d.size}")

    def fit(lateral_m: np.ndarray) -> dict[str, float]:
        lateral = np.asarray(lateral_m, dtype=np.float64)
        slope = float(d @ lateral / (d @ d))  # lateral = slope * distance
        return {"final_mm": round(1e3 * float(lateral[-1]), 4),
                "min_mm": round(1e3 * float(lateral.min()), 4),
                "max_mm": round(1e3 * float(lateral.max()), 4),
                # the odometry left of the truth is the truth turned clockwise from it
                "rotation_deg": round(math.degrees(math.atan(-slope)), 6),
                "off_line_mm": round(1e3 * float(np.max(np.abs(lateral - slope * d))), 4)}

    return {
        "direction_deg": direction_deg,
        "distance_m": round(float(d[-1]), 6),
        "gains_only": fit(track.lateral_gains_only_m),
        "with_table": fit(track.lateral_with_table_m),
        "roller_phase": fit(track.lateral_roller_phase_m),
        "samples": [[round(float(x), 4)] + [round(1e3 * float(e), 4) for e in errors]
                    for x, *errors in zip(d, track.lateral_gains_only_m,
                                          track.lateral_with_table_m,
                                          track.lateral_roller_phase_m, strict=True)],
    }


def spread(values: Sequence[float]) -> dict[str, float]:
    """Median, 95th percentile (linear interpolation) and worst of ``|values|``.

    Example:
        >>> spread([1.0, -3.0, 2.0])
        {'median': 2.0, 'p95': 2.9, 'worst': 3.0}
    """
    magnitudes = np.abs(np.asarray(values, dtype=np.float64))
    return {"median": round(float(np.median(magnitudes)), 6),
            "p95": round(float(np.percentile(magnitudes, 95.0)), 6),
            "worst": round(float(np.max(magnitudes)), 6)}


def _summary(results: Sequence[dict[str, Any]], names: Sequence[str], compared: str,
             labels: Sequence[Any]) -> dict[str, Any]:
    summary: dict[str, Any] = {
        model: {name: spread([r[model][name] for r in results]) for name in names}
        for model in ("gains_only", "with_table")
    }
    summary["worse_with_table"] = [
        label for label, r in zip(labels, results, strict=True)
        if r["with_table"][compared] > r["gains_only"][compared]]
    return summary


def _differences(results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    return {name: spread([r["measured_minus_table"][name] for r in results])
            for name in ("scale_pct", "rotation_deg")}


def summarise(rows: Sequence[dict[str, Any]],
              mid_rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Median, p95 and worst (of magnitudes) of the direction results, with and without
    the table, and of the fresh rows minus the shipped or interpolated table.

    ``worse_with_table`` lists the directions (deg) whose position error (``error_pct``)
    the table makes larger.
    """
    residuals = ("error_pct", "scale_error_pct", "rotation_deg")
    return {
        "rows": _summary(rows, residuals, "error_pct", [r["direction_deg"] for r in rows]),
        "rows_measured_minus_shipped": _differences(rows),
        "mid_rows": _summary(mid_rows, residuals, "error_pct",
                             [r["direction_deg"] for r in mid_rows]),
        "mid_rows_measured_minus_interpolated": _differences(mid_rows),
    }


def summarise_speed(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Median, p95 and worst of the rows driven at another speed, with and without the
    table, and the same of the diagonal rows (45 + 90 k deg) alone."""
    residuals = ("error_pct", "scale_error_pct", "rotation_deg")
    diagonals = [r for r in rows if r["direction_deg"] % 90.0 == 45.0]
    return {
        "rows": _summary(rows, residuals, "error_pct", [r["direction_deg"] for r in rows]),
        "diagonals": _summary(diagonals, residuals, "error_pct",
                              [r["direction_deg"] for r in diagonals]),
    }


def summarise_routes(routes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Median, p95 and worst of the route errors, with and without the table.

    ``worse_with_table`` lists the routes (index) whose final error the table makes larger.
    """
    errors = ("final_error_mm", "final_error_pct", "max_error_mm", "max_error_pct")
    return _summary(routes, errors, "final_error_mm", range(len(routes)))
