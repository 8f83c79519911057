"""Odometry check: the shipped axis gains and direction table against the plant, out of sample.

``calibrate.py`` fits robot.yaml's ``base.odometry_direction_table_deg`` from one move per
15 degrees of body direction: from the origin at yaw 0, 0.4 m/s with 0.8 m/s^2 ramps and
2 s of cruise (about 1 m), the heading held. :func:`check_odometry` measures, on the
plant alone (no ROS), the odometry of the shipped model (robot.yaml as shipped: the axis
gains and the table) against ground truth on motion the fit never saw:

1. **Every table row** (``TABLE_DIRECTIONS_DEG``), driven at ``CHECK_SPEED_M_S`` with
   ``CHECK_ACCEL_M_S2`` ramps and ``CHECK_CRUISE_S`` of cruise (about 0.75 m), from each
   start heading of ``CHECK_START_YAWS_DEG``: another speed, acceleration, distance (so
   the rollers end at another phase) and heading in the world than the fitted move.
   This re-measures each row (its repeatability: the fresh row minus the shipped one)
   and gives the residual of the corrected odometry there.
2. **The mid-row directions** (``MID_ROW_DIRECTIONS_DEG``, 7.5 + 15 k deg), by the same
   moves: directions whose correction is interpolated, not measured.
3. **Seeded random routes** (:func:`random_routes`): polylines of ``ROUTE_SEGMENTS``
   segments in uniformly random directions, ``ROUTE_LENGTH_M`` long, at
   ``ROUTE_SPEED_M_S`` with ``ROUTE_ACCEL_M_S2`` ramps, the heading held at a random
   start heading and the plant at rest at each corner, in one run per route: the final
   and largest position error of the odometry against the truth along the way.
4. **Every table row at other speeds** (``SPEED_CHECK_M_S``), from the fit's heading 0
   with the fit's ramps and cruise time: the speed (and so the distance) is all that
   changes. The diagonals, where two wheels stand still, change most.
5. **Long tracks** (``TRACK_DIRECTIONS_DEG``): one straight move per direction at the
   fit's speed and ramps with ``TRACK_CRUISE_S`` of cruise (2.5-2.6 m) from heading 0,
   the lateral error sampled along the way (:func:`track_result`). A direction table
   holds a rotation, a lateral error growing in proportion to the distance; the track
   shows what the error does instead. On a diagonal it wanders by several mm back and
   forth over a metre or two, so a rotation fitted on one move length is right only
   for moves that end at the same point of the wander (docs/equations.md). The tracks
   also integrate the odometry through :class:`RollerPhaseForward`, which follows the
   tilt of the roller each wheel stands on.

Every move is measured twice on the same motion: with the gains only (the odometry as
the kinematic model reports it) and with the direction table applied to each 4 ms
increment, as the observer applies it (``EncoderOdometry``). Both rotate the increments
by the true yaw, so the check isolates the translation model from the yaw estimate.
The moves run in parallel processes. ``omni-humanoid bench odometry`` prints the JSON.
"""

from __future__ import annotations

import math
import os
import platform
import resource
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni_humanoid_core.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.robot_config import RobotConfig, load_robot_config
from omni_humanoid_core.roller_phase import RollerPhaseForward
from omni_humanoid_sim.calibrate import (
    CRUISE_S,
    TABLE_ACCEL_M_S2,
    TABLE_DIRECTIONS_DEG,
    TABLE_SPEED_M_S,
    Drive,
    Move,
)

#: Direction moves of the check: cruise speed (m/s), ramp acceleration (m/s^2) and cruise
#: time (s); the fit used 0.4 m/s, 0.8 m/s^2 and 2 s.
CHECK_SPEED_M_S = 0.25
CHECK_ACCEL_M_S2 = 0.5
CHECK_CRUISE_S = 2.5
#: Start headings of the direction moves in odom (deg; the fit's was 0). The plant's floor
#: contact is not isotropic in the world frame: a move's scale repeats every quarter turn
#: of heading and differs most at 45 deg (docs/equations.md, "Odometry calibration"). So
#: 90 changes the speed and distance alone, and 45 the heading as well.
CHECK_START_YAWS_DEG = (90.0, 45.0)
#: Cruise speeds of the speed check (m/s), each with the fit's 0.8 m/s^2 ramps and 2 s of
#: cruise from heading 0: slower than the fit's 0.4 m/s, and the diagonal speed of both
#: axes at their 0.4 m/s limit.
SPEED_CHECK_M_S = (0.25, 0.566)
#: Long tracks: body directions (deg: an axis, a diagonal, the other axis, the other
#: diagonal), cruise time at the fit's speed and ramps (s), and the spacing of the samples
#: kept, in true distance along the track (m).
TRACK_DIRECTIONS_DEG = (0.0, 45.0, 90.0, 135.0)
TRACK_CRUISE_S = 6.0
TRACK_SAMPLE_M = 0.05
#: Halfway between the table's rows (deg).
MID_ROW_DIRECTIONS_DEG = tuple(d + 7.5 for d in TABLE_DIRECTIONS_DEG)
#: Random routes: segments per route (inclusive range), segment length (m), cruise
#: speed (m/s) and ramp acceleration (m/s^2).
ROUTE_SEGMENTS = (4, 6)
ROUTE_LENGTH_M = (0.5, 1.5)
ROUTE_SPEED_M_S = 0.3
ROUTE_ACCEL_M_S2 = 0.6


@dataclass(frozen=True)
class Route:
    """A polyline driven from rest to rest with the heading held.

    Attributes:
        start_yaw_rad: the heading, held along the whole route (rad, in odom).
        directions_rad: each segment's direction of travel in odom (rad).
        lengths_m: each segment's length (m).
    """

    start_yaw_rad: float
    directions_rad: tuple[float, ...]
    lengths_m: tuple[float, ...]


@dataclass(frozen=True)
class RouteRun:
    """What one route did.

    Attributes:
        corners: the :class:`Move` so far at rest after each segment, in the start frame.
        max_error_gains_only_m: the largest distance between the gains-only odometry and
            the true position at any command period (m).
        max_error_with_table_m: the same for the corrected odometry (m).
    """

    corners: tuple[Move, ...]
    max_error_gains_only_m: float
    max_error_with_table_m: float


@dataclass(frozen=True)
class Track:
    """The lateral error along one long straight move, sampled by distance.

    Attributes:
        distance_m: (n,) increasing true distance along the commanded direction (m).
        lateral_gains_only_m: (n,) the gains-only odometry minus the truth, across the
            direction of travel (m, positive to the left).
        lateral_with_table_m: (n,) the same for the corrected odometry (m).
        lateral_roller_phase_m: (n,) the same for the odometry through
            :class:`RollerPhaseForward` (no table) (m).
    """

    distance_m: np.ndarray
    lateral_gains_only_m: np.ndarray
    lateral_with_table_m: np.ndarray
    lateral_roller_phase_m: np.ndarray


def random_routes(count: int, seed: int) -> list[Route]:
    """``count`` routes from ``numpy.random.default_rng(seed)``.

    Each route has a start heading uniform in [-pi, pi) and ``ROUTE_SEGMENTS`` segments
    (uniform count), each in a direction uniform in [0, 2 pi) and ``ROUTE_LENGTH_M``
    long (uniform). The routes are drawn in order, so the first k of any count agree.

    Raises:
        ValueError: for a negative count.
    """
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    rng = np.random.default_rng(seed)
    routes = []
    for _ in range(count):
        start_yaw = float(rng.uniform(-math.pi, math.pi))
        segments = int(rng.integers(ROUTE_SEGMENTS[0], ROUTE_SEGMENTS[1] + 1))
        directions = rng.uniform(0.0, 2.0 * math.pi, segments)
        lengths = rng.uniform(ROUTE_LENGTH_M[0], ROUTE_LENGTH_M[1], segments)
        routes.append(Route(start_yaw, tuple(map(float, directions)),
                            tuple(map(float, lengths))))
    return routes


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


def _kinematics(cfg: RobotConfig) -> BaseKinematics:
    return BaseKinematics.from_geometry(cfg.base, KinematicsMode.PHYSICAL)


def _direction_move(cfg: RobotConfig, direction_deg: float, start_yaw_deg: float,
                    speed_m_s: float = CHECK_SPEED_M_S, accel_m_s2: float = CHECK_ACCEL_M_S2,
                    cruise_s: float = CHECK_CRUISE_S) -> Move:
    heading = math.radians(direction_deg)
    twist = np.array([math.cos(heading), math.sin(heading), 0.0]) * speed_m_s
    with Drive(cfg, _kinematics(cfg), start_yaw_rad=math.radians(start_yaw_deg),
               correction=OdometryCorrection.from_geometry(cfg.base)) as plant:
        plant.leg(twist, accel_m_s2, hold_yaw=True, cruise_s=cruise_s)
        return plant.displacement()


def _speed_key(speed_m_s: float) -> str:
    return f"speed_{speed_m_s:g}"


def _route_run(cfg: RobotConfig, route: Route) -> RouteRun:
    peaks = [0.0, 0.0]

    def track(move: Move) -> None:
        peaks[0] = max(peaks[0], float(np.hypot(*(move.odometry_xy_m - move.true_xy_m))))
        peaks[1] = max(peaks[1], float(np.hypot(*(move.corrected_xy_m - move.true_xy_m))))

    corners = []
    with Drive(cfg, _kinematics(cfg), start_yaw_rad=route.start_yaw_rad,
               correction=OdometryCorrection.from_geometry(cfg.base), on_sample=track) as plant:
        for direction, length in zip(route.directions_rad, route.lengths_m, strict=True):
            body = direction - route.start_yaw_rad  # the heading is held
            twist = np.array([math.cos(body), math.sin(body), 0.0]) * ROUTE_SPEED_M_S
            ramp_s = float(np.max(np.abs(twist))) / ROUTE_ACCEL_M_S2
            # a trapezoid covers speed * (cruise + one ramp)
            plant.leg(twist, ROUTE_ACCEL_M_S2, hold_yaw=True,
                      cruise_s=length / ROUTE_SPEED_M_S - ramp_s)
            corners.append(plant.displacement())
    return RouteRun(tuple(corners), peaks[0], peaks[1])


def drive_track(cfg: RobotConfig, direction_deg: float) -> Track:
    """One long track (``TRACK_DIRECTIONS_DEG``'s move) in body direction ``direction_deg``,
    sampled every ``TRACK_SAMPLE_M`` of true distance."""
    heading = math.radians(direction_deg)
    along = np.array([math.cos(heading), math.sin(heading)])
    across = np.array([-along[1], along[0]])
    samples: list[tuple[float, float, float, float]] = []

    def sample(move: Move) -> None:
        phased = move.roller_phase_xy_m
        assert phased is not None  # the drive has a roller-phase map
        samples.append((float(move.true_xy_m @ along),
                        float((move.odometry_xy_m - move.true_xy_m) @ across),
                        float((move.corrected_xy_m - move.true_xy_m) @ across),
                        float((phased - move.true_xy_m) @ across)))

    with Drive(cfg, _kinematics(cfg), correction=OdometryCorrection.from_geometry(cfg.base),
               on_sample=sample, roller_phase=RollerPhaseForward(cfg.base)) as plant:
        plant.leg(np.array([along[0], along[1], 0.0]) * TABLE_SPEED_M_S, TABLE_ACCEL_M_S2,
                  hold_yaw=True, cruise_s=TRACK_CRUISE_S)
    # the first sample past each multiple of TRACK_SAMPLE_M (the rest at the end is
    # dropped: its distance no longer grows)
    rows, next_m = [], TRACK_SAMPLE_M
    for row in samples:
        if row[0] >= next_m:
            rows.append(row)
            next_m = (math.floor(row[0] / TRACK_SAMPLE_M) + 1) * TRACK_SAMPLE_M
    distance, gains_only, with_table, phased = (np.array(column)
                                                for column in zip(*rows, strict=True))
    return Track(distance, gains_only, with_table, phased)


def _print_stderr(text: str) -> None:
    print(text, file=sys.stderr)


def _stdout_to_stderr() -> None:
    """Send a worker's stdout to stderr: PyBullet prints ``argv[0]=`` there per plant."""
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())


def _cpu_s() -> float:
    """CPU time of this process and its finished children (the pool's workers), s."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def _heading_key(start_yaw_deg: float) -> str:
    return f"start_yaw_{start_yaw_deg:g}"


def check_odometry(*, routes: int, seed: int, jobs: int, robot_config: str | None = None,
                   progress: Callable[[str], None] = _print_stderr) -> dict[str, Any]:
    """Measure the shipped odometry model out of sample (the module docstring says how).

    With 10 routes it drives about 800 s of sim time in about 4 min of CPU: 2 min of
    wall time on two free cores, much longer on busy ones.

    Args:
        routes: number of random routes, at least 1.
        seed: the routes' seed (``numpy.random.default_rng``).
        jobs: parallel processes.
        robot_config: robot.yaml path (default: the package's).
        progress: called with a line per finished move.

    Returns:
        A JSON-able dict: the settings; the wall and CPU time (s, the CPU of every
        process); ``summary``, per start heading (``start_yaw_<deg>``: :func:`summarise`
        of its directions), per check speed (``speed_<m/s>``: :func:`summarise_speed`) and
        of the routes (:func:`summarise_routes`) and per long track
        (``direction_<deg>``: :func:`track_result` without its samples); ``directions``,
        per start heading its ``rows`` and ``mid_rows`` and per check speed its ``rows``
        (:func:`direction_result`); ``routes`` (:func:`route_result`); and ``tracks``
        (:func:`track_result`, with the samples).

    Raises:
        ValueError: for fewer than one job or route.
    """
    if jobs < 1 or routes < 1:
        raise ValueError(f"jobs and routes must be >= 1, got {jobs} and {routes}")
    cfg = load_robot_config(robot_config)
    correction = OdometryCorrection.from_geometry(cfg.base)
    planned = random_routes(routes, seed)
    moves = [(yaw, d) for yaw in CHECK_START_YAWS_DEG
             for d in TABLE_DIRECTIONS_DEG + MID_ROW_DIRECTIONS_DEG]
    start, cpu_start = time.perf_counter(), _cpu_s()
    with ProcessPoolExecutor(jobs, initializer=_stdout_to_stderr) as pool:
        # the long routes first, so that the short moves fill in at the end
        route_futures = [pool.submit(_route_run, cfg, route) for route in planned]
        move_futures = [pool.submit(_direction_move, cfg, d, yaw) for yaw, d in moves]
        speed_moves = [(v, d) for v in SPEED_CHECK_M_S for d in TABLE_DIRECTIONS_DEG]
        speed_futures = [pool.submit(_direction_move, cfg, d, 0.0, v, TABLE_ACCEL_M_S2,
                                     CRUISE_S) for v, d in speed_moves]
        track_futures = [pool.submit(drive_track, cfg, d) for d in TRACK_DIRECTIONS_DEG]
        labels: dict[Future[Any], str] = {f: f"route {i}" for i, f in enumerate(route_futures)}
        labels.update({f: f"track at {d:g} deg"
                       for f, d in zip(track_futures, TRACK_DIRECTIONS_DEG, strict=True)})
        labels.update({f: f"{d:g} deg from heading {yaw:g} deg"
                       for f, (yaw, d) in zip(move_futures, moves, strict=True)})
        labels.update({f: f"{d:g} deg at {v:g} m/s"
                       for f, (v, d) in zip(speed_futures, speed_moves, strict=True)})
        for done, future in enumerate(as_completed(labels), start=1):
            progress(f"bench odometry: {done}/{len(labels)} {labels[future]} "
                     f"({time.perf_counter() - start:.0f} s)")
    route_results = [route_result(route, future.result())
                     for route, future in zip(planned, route_futures, strict=True)]
    rows = len(TABLE_DIRECTIONS_DEG)
    directions: dict[str, dict[str, list[dict[str, Any]]]] = {}
    summary: dict[str, Any] = {}
    for yaw in CHECK_START_YAWS_DEG:
        results = [direction_result(d, future.result(), correction)
                   for (move_yaw, d), future in zip(moves, move_futures, strict=True)
                   if move_yaw == yaw]
        directions[_heading_key(yaw)] = {"rows": results[:rows], "mid_rows": results[rows:]}
        summary[_heading_key(yaw)] = summarise(results[:rows], results[rows:])
    for speed in SPEED_CHECK_M_S:
        results = [direction_result(d, future.result(), correction)
                   for (v, d), future in zip(speed_moves, speed_futures, strict=True)
                   if v == speed]
        directions[_speed_key(speed)] = {"rows": results}
        summary[_speed_key(speed)] = summarise_speed(results)
    summary["routes"] = summarise_routes(route_results)
    tracks = [track_result(d, future.result())
              for d, future in zip(TRACK_DIRECTIONS_DEG, track_futures, strict=True)]
    summary["tracks"] = {f"direction_{t['direction_deg']:g}": {
        key: t[key] for key in ("distance_m", "gains_only", "with_table", "roller_phase")}
        for t in tracks}
    return {
        "benchmark": "odometry",
        "wall_s": round(time.perf_counter() - start, 1),
        "cpu_s": round(_cpu_s() - cpu_start, 1),
        "jobs": jobs,
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
        "direction_moves": {"speed_m_s": CHECK_SPEED_M_S, "accel_m_s2": CHECK_ACCEL_M_S2,
                            "cruise_s": CHECK_CRUISE_S,
                            "start_yaws_deg": list(CHECK_START_YAWS_DEG)},
        "speed_moves": {"speeds_m_s": list(SPEED_CHECK_M_S), "accel_m_s2": TABLE_ACCEL_M_S2,
                        "cruise_s": CRUISE_S, "start_yaw_deg": 0.0},
        "route_moves": {"count": routes, "seed": seed, "segments": list(ROUTE_SEGMENTS),
                        "length_m": list(ROUTE_LENGTH_M), "speed_m_s": ROUTE_SPEED_M_S,
                        "accel_m_s2": ROUTE_ACCEL_M_S2},
        "track_moves": {"directions_deg": list(TRACK_DIRECTIONS_DEG),
                        "speed_m_s": TABLE_SPEED_M_S, "accel_m_s2": TABLE_ACCEL_M_S2,
                        "cruise_s": TRACK_CRUISE_S, "sample_m": TRACK_SAMPLE_M,
                        "start_yaw_deg": 0.0},
        "summary": summary,
        "directions": directions,
        "routes": route_results,
        "tracks": tracks,
    }
