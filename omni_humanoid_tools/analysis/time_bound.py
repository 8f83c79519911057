"""The time-optimal bound of a route: per-axis rest-to-rest trapezoids in the body frame.

A route of straight segments, stopping at each goal, driven with the heading held (the
position loop holds the initial yaw), cannot take less time than the sum over segments of
the slowest body axis' minimum rest-to-rest time under that axis' velocity and acceleration
limits: each axis alone already needs that long, whatever the others do. The yaw axis
does not move, so it adds nothing. Jerk is not limited, so the bound is not reachable
exactly by a jerk-limited reference; it is the floor every controller is measured against
(issue 14: 17.0 s for config/scenarios/four_points.yaml with the shipped limits).

numpy only: no ROS, no bag.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray


def rest_to_rest_time_s(distance: ArrayLike, max_velocity: ArrayLike,
                        max_acceleration: ArrayLike) -> FloatArray:
    """The minimum time to move ``distance`` from rest to rest under |v| <= v, |a| <= a.

    Elementwise: ``d/v + v/a`` (a trapezoid: accelerate at a, cruise at v, brake at a) when
    ``d >= v^2/a``, else ``2 sqrt(d/a)`` (a triangle that never reaches v). ``d`` is taken
    as ``|distance|``; both branches give ``2 v/a`` at ``d = v^2/a``.

    Example:
        >>> rest_to_rest_time_s([1.0, 0.1, 0.0], 0.4, 0.8).round(4).tolist()
        [3.0, 0.7071, 0.0]
    """
    d = np.abs(np.asarray(distance, dtype=np.float64))
    v = np.asarray(max_velocity, dtype=np.float64)
    a = np.asarray(max_acceleration, dtype=np.float64)
    if np.any(v <= 0.0) or np.any(a <= 0.0):
        raise ValueError(f"limits must be positive, got v={v.tolist()} a={a.tolist()}")
    cruise = d >= v * v / a
    result: FloatArray = np.where(cruise, d / v + v / a, 2.0 * np.sqrt(d / a))
    return result


def body_displacements(start_xy: Sequence[float], goals_xy: ArrayLike,
                       heading_rad: float) -> FloatArray:
    """(N, 2) body-frame (x, y) of each segment start -> goal 1 -> goal 2 ... (m).

    The world displacement of each segment rotated by ``-heading_rad`` (the held yaw).

    Example:
        >>> body_displacements((0.0, 0.0), [[0.0, 1.0], [1.0, 1.0]], np.pi / 2).round(6)
        array([[ 1.,  0.],
               [ 0., -1.]])
    """
    points = np.vstack([np.asarray(start_xy, dtype=np.float64).reshape(1, 2),
                        np.asarray(goals_xy, dtype=np.float64).reshape(-1, 2)])
    world = np.diff(points, axis=0)
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return np.column_stack([c * world[:, 0] + s * world[:, 1],
                            -s * world[:, 0] + c * world[:, 1]])


def segment_bounds_s(start_xy: Sequence[float], goals_xy: ArrayLike, heading_rad: float,
                     max_velocity: Sequence[float], max_acceleration: Sequence[float]
                     ) -> FloatArray:
    """Each segment's bound (s): the largest rest-to-rest time of the body x and y axes.

    ``max_velocity`` and ``max_acceleration`` are per axis (x, y[, yaw]); the yaw entry,
    if given, is unused (the heading is held).
    """
    body = body_displacements(start_xy, goals_xy, heading_rad)
    if len(body) == 0:
        return np.empty(0)
    times = rest_to_rest_time_s(body, np.asarray(max_velocity, dtype=np.float64)[:2],
                                np.asarray(max_acceleration, dtype=np.float64)[:2])
    result: FloatArray = np.max(times, axis=1)
    return result


def time_optimal_bound_s(start_xy: Sequence[float], goals_xy: ArrayLike, heading_rad: float,
                         max_velocity: Sequence[float], max_acceleration: Sequence[float]
                         ) -> float:
    """The time-optimal bound (s) of a route that stops at each goal, heading held.

    The sum of :func:`segment_bounds_s`: start -> goal 1 -> goal 2 ..., each segment's
    displacement in the body frame of ``heading_rad``, each body axis' trapezoid (or
    triangle) under its limits, the slowest axis per segment.

    Example:
        >>> goals = [[1.0, 0.5], [2.0, 2.0], [0.5, 3.0], [-1.0, 1.0]]  # four_points
        >>> round(time_optimal_bound_s((0.0, 0.0), goals, 0.0, [0.4, 0.4, 1.0],
        ...                            [0.8, 0.8, 2.0]), 6)
        17.0
    """
    return float(np.sum(segment_bounds_s(start_xy, goals_xy, heading_rad, max_velocity,
                                         max_acceleration)))
