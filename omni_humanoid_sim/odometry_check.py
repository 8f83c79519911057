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

The moves and their settings (the constants named above) are in
:mod:`omni_humanoid_sim.odometry_moves`, their residuals and summaries in
:mod:`omni_humanoid_sim.odometry_results`. This module runs the moves in parallel
processes and gathers the JSON that ``omni-humanoid bench odometry`` prints.
"""

from __future__ import annotations

import os
import platform
import resource
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any

from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_sim.calibrate import (
    CRUISE_S,
    TABLE_ACCEL_M_S2,
    TABLE_DIRECTIONS_DEG,
    TABLE_SPEED_M_S,
)
from omni_humanoid_sim.odometry_moves import (
    CHECK_ACCEL_M_S2,
    CHECK_CRUISE_S,
    CHECK_SPEED_M_S,
    CHECK_START_YAWS_DEG,
    MID_ROW_DIRECTIONS_DEG,
    ROUTE_ACCEL_M_S2,
    ROUTE_LENGTH_M,
    ROUTE_SEGMENTS,
    ROUTE_SPEED_M_S,
    SPEED_CHECK_M_S,
    TRACK_CRUISE_S,
    TRACK_DIRECTIONS_DEG,
    TRACK_SAMPLE_M,
    drive_direction,
    drive_route,
    drive_track,
    random_routes,
)
from omni_humanoid_sim.odometry_results import (
    direction_result,
    route_result,
    summarise,
    summarise_routes,
    summarise_speed,
    track_result,
)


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


def _speed_key(speed_m_s: float) -> str:
    return f"speed_{speed_m_s:g}"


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
        route_futures = [pool.submit(drive_route, cfg, route) for route in planned]
        move_futures = [pool.submit(drive_direction, cfg, d, yaw) for yaw, d in moves]
        speed_moves = [(v, d) for v in SPEED_CHECK_M_S for d in TABLE_DIRECTIONS_DEG]
        speed_futures = [pool.submit(drive_direction, cfg, d, 0.0, v, TABLE_ACCEL_M_S2,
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
