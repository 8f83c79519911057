"""The moves of ``omni-humanoid bench odometry``, driven on the plant alone (no ROS).

:mod:`omni_humanoid_sim.odometry_check` says what the check measures and runs these
moves in parallel processes; :mod:`omni_humanoid_sim.odometry_results` turns what they
measured into residuals and summaries. Each move runs on a ``calibrate.Drive`` (the
plant and its wheel odometry) and reads the odometry with the gains only and with the
direction table (a ``calibrate.Move``); the long tracks also through
:class:`~omni_humanoid_core.roller_phase.RollerPhaseForward`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omni_humanoid_core.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.robot_config import RobotConfig
from omni_humanoid_core.roller_phase import RollerPhaseForward
from omni_humanoid_sim.calibrate import (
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


def _kinematics(cfg: RobotConfig) -> BaseKinematics:
    return BaseKinematics.from_geometry(cfg.base, KinematicsMode.PHYSICAL)


def drive_direction(cfg: RobotConfig, direction_deg: float, start_yaw_deg: float,
                    speed_m_s: float = CHECK_SPEED_M_S, accel_m_s2: float = CHECK_ACCEL_M_S2,
                    cruise_s: float = CHECK_CRUISE_S) -> Move:
    """One straight move in body direction ``direction_deg`` from heading ``start_yaw_deg``
    (deg), the heading held: a direction move, or with the fit's speed settings a speed
    move. Returns the displacement at rest, in the start frame."""
    heading = math.radians(direction_deg)
    twist = np.array([math.cos(heading), math.sin(heading), 0.0]) * speed_m_s
    with Drive(cfg, _kinematics(cfg), start_yaw_rad=math.radians(start_yaw_deg),
               correction=OdometryCorrection.from_geometry(cfg.base)) as plant:
        plant.leg(twist, accel_m_s2, hold_yaw=True, cruise_s=cruise_s)
        return plant.displacement()


def drive_route(cfg: RobotConfig, route: Route) -> RouteRun:
    """One random route, from rest to rest at each corner, in one run of the plant."""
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
