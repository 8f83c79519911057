"""core.goal_driver: the goal steps the position loop and the PID baseline share."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.goal_driver import DriveMode, GoalDriver
from omni_humanoid_core.goals import Goal, GoalFollower, Workspace
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.reference import (
    ReferenceGenerator,
    ReferenceState,
    SegmentPlan,
    waypoint_velocity,
)
from omni_humanoid_core.route import RouteTracker

LIMITS = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
JERK = (8.0, 8.0, 20.0)
REST = np.zeros(3)


def follower() -> GoalFollower:
    """Goals within +-5 m, reached within 4 mm (the shipped 0.4 x 10 mm)."""
    return GoalFollower(Workspace(-5.0, 5.0, -5.0, 5.0),
                        ConvergenceCriterion(eps_rel=0.0, eps_abs=0.004))


def cascade_driver(**kwargs: object) -> GoalDriver:
    """The position loop's driver: a route tracker and a reference on a 20 ms grid."""
    return GoalDriver(follower(), LIMITS, heading_rad=0.0, route=RouteTracker(),
                      reference=ReferenceGenerator(LIMITS, JERK), sample_spacing_s=0.02,
                      **kwargs)  # type: ignore[arg-type]


def test_without_a_route_tracker_no_goal_stops_and_the_last_goal_is_held() -> None:
    driver = GoalDriver(follower(), LIMITS)
    idle = driver.step(0.0, [0.2, 0.1, 0.05], REST)
    assert idle.mode is DriveMode.STOP and idle.converged and idle.reached is None
    assert idle.target.tolist() == [0.2, 0.1, 0.05]
    assert idle.heading_taken and idle.heading_rad == 0.05
    assert idle.samples is None and idle.feed_forward is None and idle.segment_start is None
    assert driver.append(1.0, 0.0, "odom") == Goal(1.0, 0.0)
    drive = driver.step(0.1, [0.5, 0.0, 0.3], [0.2, 0.0, 0.0])
    # The goal at the heading held since the first pose, not at the yaw now.
    assert drive.mode is DriveMode.TRACK and drive.target.tolist() == [1.0, 0.0, 0.05]
    assert not drive.heading_taken and not drive.converged and drive.segment_start is None
    assert driver.step(0.2, [0.995, 0.0, 0.05], REST).reached is None  # 5 mm: not yet
    reached = driver.step(0.3, [0.997, 0.0, 0.05], REST)
    assert reached.reached == Goal(1.0, 0.0) and reached.converged
    assert reached.target.tolist() == [1.0, 0.0, 0.05] and driver.queued == 0
    held = driver.step(0.4, [0.998, 0.0, 0.05], REST)
    assert held.reached is None and held.mode is DriveMode.TRACK  # announced once, held
    assert driver.replace([]) == ()
    assert driver.step(0.5, [0.998, 0.0, 0.05], REST).mode is DriveMode.STOP  # cancelled


def test_with_a_route_tracker_it_keeps_station_and_starts_the_segment_where_it_took_the_goal(
) -> None:
    driver = GoalDriver(follower(), LIMITS, heading_rad=0.3, route=RouteTracker())
    station = driver.step(0.0, [0.2, 0.1, 0.01], REST)
    assert station.mode is DriveMode.TRACK and station.converged
    assert station.target.tolist() == [0.2, 0.1, 0.3] and station.segment_start is None
    assert not station.heading_taken  # the heading was given
    assert driver.step(0.1, [0.21, 0.1, 0.0], REST).target.tolist() == [0.2, 0.1, 0.3]
    driver.append(1.0, 0.1, "odom")
    drive = driver.step(0.2, [0.21, 0.1, 0.0], REST)
    assert drive.target.tolist() == [1.0, 0.1, 0.3] and not drive.converged
    assert drive.segment_start is not None and drive.segment_start.tolist() == [0.21, 0.1]


def test_with_a_reference_it_tracks_the_plan_and_feeds_its_velocity_forward() -> None:
    driver = cascade_driver(sample_count=3, lead_s=0.03)
    driver.append(1.0, 0.0, "odom")
    start = driver.step(0.0, REST, REST)
    plan = SegmentPlan(ReferenceState.at_rest(REST), [1.0, 0.0, 0.0], 0.0, LIMITS, JERK)
    assert start.target.tolist() == [0.0, 0.0, 0.0]
    assert start.feed_forward is not None and start.samples is not None
    assert_array_equal(start.feed_forward, plan.sample(0.03).velocity)
    assert start.feed_forward[0] == pytest.approx(8.0 * 0.03**2 / 2.0, rel=0.01)  # j t^2 / 2
    assert start.samples.spacing_s == 0.02 and len(start.samples.states) == 3
    for k, state in enumerate(start.samples.states):
        assert_array_equal(state.velocity, plan.sample(0.02 * k).velocity)
    assert plan.duration_s == pytest.approx(3.1)
    # At the goal, but the reference has not arrived: not reached yet.
    late = plan.duration_s - 0.05
    near = driver.step(late, [0.999, 0.0, 0.0], REST)
    assert near.reached is None and not near.converged
    assert_array_equal(near.target, plan.sample(late).pose)
    arrived = driver.step(plan.duration_s + 0.01, [0.999, 0.0, 0.0], REST)
    assert arrived.reached == Goal(1.0, 0.0) and arrived.converged
    assert arrived.target.tolist() == [1.0, 0.0, 0.0]


def test_a_waypoint_is_passed_at_its_speed_and_reached_when_its_reference_passes_it() -> None:
    driver = cascade_driver(pass_waypoints=True, waypoint_speed_fraction=0.5)
    goals = driver.replace([(1.0, 0.0, "odom"), (2.0, 0.0, "odom")])
    assert [g.passing for g in goals] == [True, False]
    driver.step(0.0, REST, REST)
    assert driver.reference is not None
    passing = waypoint_velocity([0.0, 0.0], [1.0, 0.0], [2.0, 0.0], 0.0, LIMITS, 0.5)
    assert passing.tolist() == [0.2, 0.0, 0.0]
    assert driver.reference.sample(100.0).velocity.tolist() == [0.2, 0.0, 0.0]
    t = 0.0
    while not driver.reference.arrived(t):
        t += 0.1
    # Reached once its reference has passed it, 5 cm short (criterion: 4 mm).
    passed = driver.step(t, [0.95, 0.0, 0.0], [0.2, 0.0, 0.0])
    assert passed.reached == goals[0] and driver.queued == 1


def test_a_route_replaced_while_moving_brakes_at_once_then_starts_from_rest() -> None:
    driver = cascade_driver()
    driver.append(2.0, 0.0, "odom")
    driver.step(0.0, REST, REST)
    driver.step(1.0, [0.3, 0.0, 0.0], [0.35, 0.0, 0.0])
    driver.replace([(0.0, 1.0, "odom")])
    assert driver.replaced([0.32, 0.0, 0.0], [0.35, 0.0, 0.0])
    assert driver.reference is not None and not driver.reference.arrived(1.0)  # forgotten
    brake = driver.step(1.1, [0.35, 0.0, 0.0], [0.2, 0.0, 0.0])
    assert brake.mode is DriveMode.BRAKE and not brake.converged
    assert brake.target.tolist() == [0.35, 0.0, 0.0] and brake.feed_forward is None
    assert brake.samples is not None and brake.samples.spacing_s == 0.02
    assert [s.pose.tolist() for s in brake.samples.states] == [[0.35, 0.0, 0.0]]
    assert brake.samples.states[0].velocity.tolist() == [0.0, 0.0, 0.0]
    rest = driver.step(1.2, [0.37, 0.0, 0.0], [0.01, 0.0, 0.0])
    assert rest.mode is DriveMode.TRACK and rest.target.tolist() == [0.37, 0.0, 0.0]
    assert rest.segment_start is not None and rest.segment_start.tolist() == [0.37, 0.0]
    driver.replace([(1.0, 1.0, "odom")])
    assert not driver.replaced([0.37, 0.0, 0.0], REST)  # replaced at rest: no braking


def test_without_a_route_tracker_nothing_brakes() -> None:
    driver = GoalDriver(follower(), LIMITS)
    driver.append(2.0, 0.0, "odom")
    driver.replace([(0.0, 1.0, "odom")])
    assert not driver.replaced([0.3, 0.0, 0.0], [0.35, 0.0, 0.0])
    assert driver.step(0.0, [0.3, 0.0, 0.0], [0.35, 0.0, 0.0]).mode is DriveMode.TRACK


def test_reset_forgets_the_reference_and_at_rest_stands_on_the_grid() -> None:
    driver = cascade_driver()
    driver.append(1.0, 0.0, "odom")
    driver.step(0.0, REST, REST)
    assert driver.reference is not None
    driver.reset()
    with pytest.raises(ValueError, match="no reference planned"):
        driver.reference.sample(0.0)
    samples = driver.at_rest([0.1, 0.2, 0.3])
    assert samples is not None and samples.spacing_s == 0.02
    assert samples.states[0].pose.tolist() == [0.1, 0.2, 0.3]
    assert GoalDriver(follower(), LIMITS).at_rest(REST) is None  # no reference to publish


def test_the_driver_does_the_arithmetic_of_its_parts() -> None:
    """Bit for bit what the route tracker, the reference and the follower give composed by
    hand, as position_loop composed them before the driver, over a route with a waypoint
    passed and a pre-emption."""
    driver = cascade_driver(sample_count=7, lead_s=0.03, pass_waypoints=True)
    own, route, reference = follower(), RouteTracker(), ReferenceGenerator(LIMITS, JERK)
    path = [(1.0, 0.0, "odom"), (1.0, 0.6, "odom")]
    driver.replace(path)
    own.replace(path, pass_waypoints=True)
    rng = np.random.default_rng(3)
    pose, velocity = np.array([0.0, 0.0, 0.0]), np.zeros(3)
    announced, braking_ticks = [], 0
    for k in range(120):
        t_s = 0.1 * k
        if k == 40:
            driver.replace([(0.2, 0.2, "odom")])
            own.replace([(0.2, 0.2, "odom")], pass_waypoints=True)
        out = driver.step(t_s, pose, velocity)
        reached = (own.check_reached(pose[:2], passed=True) if reference.arrived(t_s)
                   else None)
        drive = route.update(own.target(), pose[:2], velocity[:2], own.route_id)
        assert out.reached == reached and (out.mode is DriveMode.BRAKE) == drive.braking
        announced += [reached] if reached is not None else []
        braking_ticks += drive.braking
        if drive.braking:
            reference.reset()
            velocity = 0.5 * velocity
        else:
            goal, after = own.queue.current, own.next_goal
            passing = None if goal is None or not goal.passing or after is None else (
                waypoint_velocity(pose[:2] if own.hold is None else (own.hold.x, own.hold.y),
                                  (goal.x, goal.y), (after.x, after.y), 0.0, LIMITS, 0.5))
            now = reference.update(t_s, [drive.goal_xy[0], drive.goal_xy[1], 0.0], pose,
                                   velocity, heading=0.0, target_velocity=passing)
            assert_array_equal(out.target, now.pose)
            assert out.feed_forward is not None and out.samples is not None
            assert_array_equal(out.feed_forward, reference.sample(t_s + 0.03).velocity)
            for j, state in enumerate(out.samples.states):
                assert_array_equal(state.acceleration,
                                   reference.sample(t_s + j * 0.02).acceleration)
            velocity = now.velocity + rng.normal(0.0, 0.002, 3)
            velocity[2] = 0.0
        pose = pose + 0.1 * velocity
    assert announced == [Goal(1.0, 0.0, passing=True), Goal(0.2, 0.2)] and braking_ticks == 5


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"sample_spacing_s": 0.0}, "sample_spacing_s"),
    ({"sample_count": 0}, "sample_count"),
    ({"lead_s": -0.01}, "lead_s"),
    ({"waypoint_speed_fraction": 1.5}, "waypoint_speed_fraction"),
    ({"heading_rad": math.nan}, "heading_rad"),
])
def test_bad_settings_are_refused(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GoalDriver(follower(), LIMITS, **kwargs)  # type: ignore[arg-type]


def test_a_non_finite_pose_is_refused() -> None:
    with pytest.raises(ValueError, match="pose must be finite"):
        GoalDriver(follower(), LIMITS).step(0.0, [math.nan, 0.0, 0.0], REST)
