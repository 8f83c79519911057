"""The seeded random routes of ``omni-humanoid sweep``: properties, and a few exact values."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_humanoid_tools.harness.random_routes import (
    BOX_M,
    MAX_SEGMENT_M,
    MIN_SEGMENT_M,
    random_route,
    random_routes,
    route_length_m,
    route_timeout_s,
)
from omni_humanoid_tools.harness.scenario import parse_scenario

seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_every_goal_inside_the_box_and_every_segment_in_range(seed: int) -> None:
    for route in random_routes(10, seed):
        assert 3 <= len(route.goals) <= 4
        points = [(0.0, 0.0), *route.goals]
        for a, b in itertools.pairwise(points):
            assert abs(b[0]) <= BOX_M and abs(b[1]) <= BOX_M
            assert MIN_SEGMENT_M <= math.dist(a, b) <= MAX_SEGMENT_M
            assert b == (round(b[0], 3), round(b[1], 3))  # millimetres


@settings(max_examples=25, deadline=None)
@given(seeds, st.floats(0.6, 3.0), st.floats(0.1, 0.6), st.floats(0.02, 1.5))
def test_custom_bounds_hold(seed: int, box: float, low: float, extra: float) -> None:
    high = low + extra
    route = random_route(0, seed, box_m=box, min_segment_m=low, max_segment_m=high)
    points = [(0.0, 0.0), *route.goals]
    for a, b in itertools.pairwise(points):
        assert max(abs(b[0]), abs(b[1])) <= box
        assert low <= math.dist(a, b) <= high


@settings(max_examples=25, deadline=None)
@given(seeds, st.integers(1, 12))
def test_same_seed_same_routes_and_longer_lists_extend_shorter(seed: int, count: int) -> None:
    routes = random_routes(count, seed)
    assert routes == random_routes(count, seed)
    assert random_routes(count + 3, seed)[:count] == routes
    assert [r.name for r in routes] == [f"sweep_r{i:02d}" for i in range(count)]


@settings(max_examples=25, deadline=None)
@given(seeds)
def test_timeout_is_three_times_the_route_at_0_3_mps_plus_10_s(seed: int) -> None:
    for route in random_routes(10, seed):
        length = route_length_m((0.0, 0.0), route.goals)
        assert route.timeout == math.ceil(3.0 * length / 0.3 + 10.0 - 1e-9)
        assert route.timeout >= length / 0.3 + 10.0
        assert route.tolerance == 0.01 and route.initial_pose == (0.0, 0.0, 0.0)


def test_directions_are_varied_and_seeds_differ() -> None:
    routes = random_routes(10, 0)
    headings = []
    for route in routes:
        points = [(0.0, 0.0), *route.goals]
        headings += [math.degrees(math.atan2(b[1] - a[1], b[0] - a[0])) % 360.0
                     for a, b in itertools.pairwise(points)]
    assert len(headings) >= 30
    off_axis = [h for h in headings if min(h % 90.0, 90.0 - h % 90.0) > 10.0]
    assert len(off_axis) > len(headings) / 2
    quadrants = {int(h // 90.0) for h in headings}
    assert quadrants == {0, 1, 2, 3}
    assert {len(r.goals) for r in routes} == {3, 4}
    assert random_routes(10, 1) != routes


def test_the_default_routes_are_these() -> None:
    """The first route of seed 0 (the sweep of the README): numpy's PCG64 is stable."""
    first = random_routes(1, 0)[0]
    assert first.goals == ((-0.058, 0.462), (1.634, 0.638), (1.471, -0.621), (2.273, 0.969))
    assert first.timeout == 63.0
    assert route_length_m((0.0, 0.0), first.goals) == pytest.approx(5.2171, abs=1e-4)


def test_routes_are_valid_scenarios() -> None:
    for route in random_routes(10, 7):
        data = {"name": route.name, "goals": [list(g) for g in route.goals],
                "tolerance": route.tolerance, "timeout": route.timeout}
        assert parse_scenario(data).goals == route.goals


def test_bad_bounds_are_refused() -> None:
    with pytest.raises(ValueError, match="smaller than"):
        random_route(0, 0, box_m=0.3)
    with pytest.raises(ValueError, match=r"0 < min <= max - 0\.01 m"):
        random_route(0, 0, min_segment_m=1.0, max_segment_m=0.5)
    with pytest.raises(ValueError, match=r"0 < min <= max - 0\.01 m"):
        random_route(0, 0, min_segment_m=0.5, max_segment_m=0.505)
    with pytest.raises(ValueError, match="negative"):
        random_routes(-1, 0)
    assert route_timeout_s(0.0) == 10.0
