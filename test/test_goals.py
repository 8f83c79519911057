"""Goal queue: append, replace, cancel, and rejection that leaves the queue intact."""

from __future__ import annotations

import math

import pytest

from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.goals import (
    Goal,
    GoalFollower,
    GoalQueue,
    GoalRejectedError,
    GoalSequence,
    Workspace,
)
from omni_humanoid_core.route import RouteTracker, heading_warning

WS = Workspace(-5.0, 5.0, -5.0, 5.0)


def test_append_and_pop_in_order() -> None:
    q = GoalQueue(WS)
    q.append(1.0, 0.5, "odom")
    q.append(2.0, 2.0, "odom")
    assert q.current == Goal(1.0, 0.5)
    assert q.pop_reached() == Goal(1.0, 0.5)
    assert q.current == Goal(2.0, 2.0)
    assert len(q) == 1


@pytest.mark.parametrize(
    ("x", "y", "frame", "reason"),
    [
        (math.nan, 0.0, "odom", "non-finite"),
        (0.0, math.inf, "odom", "non-finite"),
        (1.0, 1.0, "base_link", "frame"),
        (9.0, 0.0, "odom", "outside the workspace"),
    ],
)
def test_bad_goal_rejected_and_queue_intact(x: float, y: float, frame: str, reason: str) -> None:
    q = GoalQueue(WS)
    q.append(1.0, 1.0, "odom")
    with pytest.raises(GoalRejectedError, match=reason):
        q.append(x, y, frame)
    assert q.pending == (Goal(1.0, 1.0),)


def test_path_with_one_bad_point_rejected_whole() -> None:
    q = GoalQueue(WS)
    q.append(1.0, 1.0, "odom")
    with pytest.raises(GoalRejectedError, match="outside"):
        q.replace([(0.5, 0.5, "odom"), (50.0, 0.0, "odom")])
    assert q.pending == (Goal(1.0, 1.0),)


def test_path_replaces_and_empty_path_cancels() -> None:
    q = GoalQueue(WS)
    q.append(1.0, 1.0, "odom")
    q.replace([(0.5, 0.5, "odom"), (-1.0, 1.0, "odom")])
    assert q.pending == (Goal(0.5, 0.5), Goal(-1.0, 1.0))
    q.replace([])
    assert q.current is None
    with pytest.raises(IndexError):
        q.pop_reached()


def test_empty_workspace_rejected() -> None:
    with pytest.raises(ValueError, match="empty"):
        Workspace(1.0, 1.0, 0.0, 1.0)


def test_goal_sequence_pops_the_goal_at_a_point_else_the_head() -> None:
    seq = GoalSequence[Goal]()
    seq.append(Goal(1.0, 0.0))
    seq.append(Goal(2.0, 0.0))
    assert seq.pop(near=(2.0, 0.0)) == Goal(2.0, 0.0)
    seq.append(Goal(3.0, 0.0))
    assert seq.pop(near=(9.0, 9.0)) == Goal(1.0, 0.0)  # no goal there: the head
    assert seq.replace([]) == (Goal(3.0, 0.0),)
    with pytest.raises(IndexError):
        seq.pop()


def test_goal_follower_holds_the_last_goal_until_a_cancel() -> None:
    follower = GoalFollower(WS, ConvergenceCriterion(eps_rel=0.0, eps_abs=0.005))
    follower.queue.append(1.0, 0.0, "odom")
    assert follower.check_reached([0.99, 0.0]) is None  # 10 mm away: not yet
    assert follower.check_reached([0.996, 0.0]) == Goal(1.0, 0.0)
    assert follower.queue.current is None and follower.target() == Goal(1.0, 0.0)
    assert follower.check_reached([1.0, 0.0]) is None  # announced once
    assert follower.replace([]) == ()
    assert follower.target() is None


def test_route_keeps_station_and_starts_each_segment_at_the_previous_goal() -> None:
    route = RouteTracker()
    station = route.update(None, [0.2, 0.1])
    assert station.segment_start is None and station.goal_xy.tolist() == [0.2, 0.1]
    assert route.update(None, [0.25, 0.1]).goal_xy.tolist() == [0.2, 0.1]  # held, not chased
    first, second = Goal(1.0, 0.0), Goal(1.0, 2.0)
    drive = route.update(first, [0.25, 0.1])
    assert drive.goal_xy.tolist() == [1.0, 0.0] and drive.segment_start.tolist() == [0.25, 0.1]
    assert route.update(first, [0.6, 0.0]).segment_start.tolist() == [0.25, 0.1]
    assert route.update(second, [1.0, 0.0]).segment_start.tolist() == [1.0, 0.0]
    assert route.update(None, [1.0, 1.9]).goal_xy.tolist() == [1.0, 1.9]  # cancelled here


def test_a_replaced_route_brakes_to_rest_then_holds_or_starts_from_there() -> None:
    route = RouteTracker(rest_speed_m_s=0.02)
    first = Goal(2.0, 0.0)
    assert not route.update(first, [0.0, 0.0], [0.0, 0.0], route_id=0).braking
    assert not route.update(first, [0.5, 0.0], [0.4, 0.0], route_id=0).braking
    # Cancel (an empty path) at 0.4 m/s: brake while moving...
    for x, v in ((0.55, 0.4), (0.6, 0.2), (0.62, 0.021)):
        drive = route.update(None, [x, 0.0], [v, 0.0], route_id=1)
        assert drive.braking and drive.goal_xy.tolist() == [x, 0.0]
    # ...then hold where it came to rest, not where the cancel came.
    held = route.update(None, [0.63, 0.0], [0.01, 0.0], route_id=1)
    assert not held.braking and held.goal_xy.tolist() == [0.63, 0.0]
    assert route.update(None, [0.631, 0.0], [0.0, 0.0], route_id=1).goal_xy.tolist() == [
        0.63, 0.0]
    # A pre-empting path while moving: brake, then its first segment starts at rest.
    route.update(first, [0.63, 0.0], [0.0, 0.0], route_id=2)
    route.update(first, [1.0, 0.0], [0.4, 0.0], route_id=2)
    other = Goal(0.0, 1.0)
    assert route.update(other, [1.05, 0.0], [0.35, 0.0], route_id=3).braking
    drive = route.update(other, [1.1, 0.0], [0.0, 0.0], route_id=3)
    assert not drive.braking and drive.segment_start.tolist() == [1.1, 0.0]
    assert drive.goal_xy.tolist() == [0.0, 1.0]
    # Replaced at rest: no braking at all.
    assert not route.update(first, [1.1, 0.0], [0.0, 0.0], route_id=4).braking


def test_each_accepted_path_is_a_new_route() -> None:
    follower = GoalFollower(Workspace(-10, 10, -10, 10), ConvergenceCriterion(0.0, 0.005))
    assert follower.route_id == 0
    follower.queue.append(1.0, 0.0, "odom")
    assert follower.route_id == 0  # appending continues the route
    follower.replace([(1.0, 1.0, "odom")])
    follower.replace([])
    assert follower.route_id == 2
    with pytest.raises(GoalRejectedError):
        follower.replace([(math.nan, 0.0, "odom")])
    assert follower.route_id == 2  # a rejected path changes nothing


@pytest.mark.parametrize(("error_deg", "warned"), [(4.9, False), (-5.1, True), (365.0, False)])
def test_heading_warning_beyond_five_degrees(error_deg: float, warned: bool) -> None:
    assert (heading_warning(math.radians(error_deg)) is not None) is warned


def test_a_path_with_pass_waypoints_passes_every_point_but_the_last() -> None:
    follower = GoalFollower(WS, ConvergenceCriterion(eps_rel=0.0, eps_abs=0.005))
    goals = follower.replace([(1.0, 0.0, "odom"), (2.0, 0.0, "odom"), (2.0, 1.0, "odom")],
                             pass_waypoints=True)
    assert [g.passing for g in goals] == [True, True, False]
    assert follower.next_goal == goals[1]
    # A waypoint is passed once its reference has passed it, wherever the robot is...
    assert follower.check_reached((0.9, 0.0)) is None
    assert follower.check_reached((0.9, 0.0), passed=True) == goals[0]
    assert follower.check_reached((1.9, 0.1), passed=True) == goals[1]
    # ...and the last point still needs the criterion.
    assert follower.check_reached((2.0, 0.9), passed=True) is None
    assert follower.check_reached((2.0, 0.998), passed=True) == goals[2]
    assert follower.next_goal is None
    # Without the option, every point of a path stops.
    stops = follower.replace([(1.0, 0.0, "odom"), (2.0, 0.0, "odom")])
    assert not any(g.passing for g in stops)
