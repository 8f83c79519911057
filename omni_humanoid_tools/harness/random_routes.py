"""Seeded random routes for ``omni-humanoid sweep``: pure, no ROS, no files.

Route ``i`` of ``seed`` comes from its own numpy Generator seeded with ``[seed, i]``, so the
same seed always gives the same routes, and the first routes of a longer list are the routes
of a shorter one. Each route starts at the origin with yaw 0 and has 3 or 4 goals; every
segment (the first one from the start) has a uniformly random direction and a length
uniform in ``[min_segment_m, max_segment_m]``, and every goal lies in the square
``|x|, |y| <= box_m``. A draw that leaves the square is drawn again. Goals are rounded to
the millimetre before they are checked, so the rounded route obeys every bound.

The plant's floor is an unbounded plane and the goal workspace of config/cascade.yaml is
±10 m, so the default ±2.5 m square keeps every route well inside both.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from omni_humanoid_tools.harness.scenario import Scenario

#: Half the side of the square every goal lies in (m).
BOX_M = 2.5
MIN_SEGMENT_M = 0.4
MAX_SEGMENT_M = 2.0
#: The number of goals of a route, drawn uniformly from these.
GOAL_COUNTS = (3, 4)
TOLERANCE_M = 0.01
#: The timeout is TIMEOUT_FACTOR times the route length at TIMEOUT_SPEED_MPS, plus
#: TIMEOUT_MARGIN_S: generous, since a route stops at every goal.
TIMEOUT_SPEED_MPS = 0.3
TIMEOUT_FACTOR = 3.0
TIMEOUT_MARGIN_S = 10.0
#: Goals are rounded to this many decimals (m).
DECIMALS = 3
#: The narrowest range of segment lengths: rounding moves a goal by up to 0.7 mm, so a
#: draw must have room to land inside the range after it.
MIN_RANGE_M = 0.01


def route_length_m(start: Sequence[float], goals: Sequence[Sequence[float]]) -> float:
    """The length of the polyline from ``start`` through ``goals`` (m).

    Example:
        >>> route_length_m((0.0, 0.0), [(3.0, 4.0), (3.0, 5.0)])
        6.0
    """
    points = [tuple(start), *(tuple(g) for g in goals)]
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


def route_timeout_s(length_m: float) -> float:
    """The timeout of a route of ``length_m`` metres (s), rounded up to a whole second.

    Example:
        >>> route_timeout_s(3.0)
        40.0
    """
    return float(math.ceil(TIMEOUT_FACTOR * length_m / TIMEOUT_SPEED_MPS + TIMEOUT_MARGIN_S
                           - 1e-9))


def route_name(index: int) -> str:
    """The scenario name of route ``index``.

    Example:
        >>> route_name(3)
        'sweep_r03'
    """
    return f"sweep_r{index:02d}"


def _next_goal(rng: np.random.Generator, at: tuple[float, float], box_m: float,
               min_segment_m: float, max_segment_m: float) -> tuple[float, float]:
    """A goal a random segment away from ``at`` inside the square (drawn until it fits)."""
    while True:
        heading = rng.uniform(0.0, 2.0 * math.pi)
        length = rng.uniform(min_segment_m, max_segment_m)
        x = round(at[0] + length * math.cos(heading), DECIMALS)
        y = round(at[1] + length * math.sin(heading), DECIMALS)
        if (abs(x) <= box_m and abs(y) <= box_m
                and min_segment_m <= math.dist(at, (x, y)) <= max_segment_m):
            return x, y


def random_route(index: int, seed: int, *, box_m: float = BOX_M,
                 min_segment_m: float = MIN_SEGMENT_M, max_segment_m: float = MAX_SEGMENT_M,
                 tolerance_m: float = TOLERANCE_M) -> Scenario:
    """Route ``index`` of ``seed`` as a scenario (cascade, noise seed 0, default noise).

    Raises:
        ValueError: bounds that no segment can meet (a box smaller than ``min_segment_m``,
            or segment lengths out of order or less than :data:`MIN_RANGE_M` apart).
    """
    if not 0.0 < min_segment_m <= max_segment_m - MIN_RANGE_M:
        raise ValueError(f"segment lengths must satisfy 0 < min <= max - {MIN_RANGE_M:g} m, "
                         f"got {min_segment_m}, {max_segment_m}")
    if box_m < min_segment_m:
        raise ValueError(f"box_m {box_m} is smaller than min_segment_m {min_segment_m}")
    rng = np.random.default_rng([seed, index])
    count = int(rng.choice(GOAL_COUNTS))
    at = (0.0, 0.0)
    goals = []
    for _ in range(count):
        at = _next_goal(rng, at, box_m, min_segment_m, max_segment_m)
        goals.append(at)
    length = route_length_m((0.0, 0.0), goals)
    return Scenario(name=route_name(index), initial_pose=(0.0, 0.0, 0.0), goals=tuple(goals),
                    tolerance=tolerance_m, timeout=route_timeout_s(length))


def random_routes(count: int, seed: int, *, box_m: float = BOX_M,
                  min_segment_m: float = MIN_SEGMENT_M, max_segment_m: float = MAX_SEGMENT_M,
                  tolerance_m: float = TOLERANCE_M) -> list[Scenario]:
    """``count`` random routes of ``seed`` (module docstring), ``sweep_r00`` first.

    Raises:
        ValueError: a negative count or a negative seed, or bounds no segment can meet.
    """
    if count < 0 or seed < 0:
        raise ValueError(f"count and seed must not be negative, got {count}, {seed}")
    return [random_route(i, seed, box_m=box_m, min_segment_m=min_segment_m,
                         max_segment_m=max_segment_m, tolerance_m=tolerance_m)
            for i in range(count)]
