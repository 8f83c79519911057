"""core.reference: time-optimal, jerk-limited segment references (Ruckig)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from omni_humanoid_core.kinematics import rotate_world_to_body
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.reference import (
    ReferenceGenerator,
    ReferenceSamples,
    ReferenceState,
    SegmentPlan,
    waypoint_velocity,
)

LIMITS = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
JERK = (8.0, 8.0, 20.0)


def samples(plan: SegmentPlan, n: int = 400) -> list[ReferenceState]:
    return [plan.sample(t) for t in np.linspace(0.0, plan.duration_s, n)]


def trapezoid_time(distance: float, v: float, a: float) -> float:
    return distance / v + v / a if distance >= v * v / a else 2.0 * math.sqrt(distance / a)


def test_one_axis_takes_the_trapezoid_plus_the_jerk_ramps() -> None:
    # Rest to rest over 1 m: 2.5 s cruise-equivalent + 0.5 s of ramps, and the jerk
    # limit adds a / j = 0.1 s (the acceleration ramps up and down at 8 m/s^3).
    plan = SegmentPlan(ReferenceState.at_rest([0, 0, 0]), [1.0, 0.0, 0.0], 0.0, LIMITS, JERK)
    assert plan.duration_s == pytest.approx(trapezoid_time(1.0, 0.4, 0.8) + 0.8 / 8.0)
    peak = np.max([abs(s.velocity[0]) for s in samples(plan)])
    assert peak == pytest.approx(0.4)


@settings(max_examples=60, deadline=None)
@given(dx=st.floats(-3.0, 3.0), dy=st.floats(-3.0, 3.0),
       heading=st.floats(-math.pi, math.pi))
def test_a_rest_to_rest_segment_is_straight_and_within_the_limits(
        dx: float, dy: float, heading: float) -> None:
    if math.hypot(dx, dy) < 1e-3:
        return
    start = np.array([0.3, -0.2, heading])
    goal = start + np.array([dx, dy, 0.0])
    plan = SegmentPlan(ReferenceState.at_rest(start), goal, heading, LIMITS, JERK)
    unit = np.array([dx, dy]) / math.hypot(dx, dy)
    normal = np.array([-unit[1], unit[0]])
    for s in samples(plan, 120):
        assert abs(float((s.pose[:2] - start[:2]) @ normal)) < 1e-9  # on the segment
        body_v = rotate_world_to_body(s.velocity, heading)
        body_a = rotate_world_to_body(s.acceleration, heading)
        assert np.all(np.abs(body_v) <= np.array(LIMITS.max_velocity) + 1e-9)
        assert np.all(np.abs(body_a) <= np.array(LIMITS.max_acceleration) + 1e-9)
    end = plan.sample(plan.duration_s + 1.0)
    assert end.pose.tolist() == goal.tolist()
    assert end.velocity.tolist() == end.acceleration.tolist() == [0.0, 0.0, 0.0]
    # The slowest axis sets the time: never faster than its trapezoid.
    body = rotate_world_to_body(np.array([dx, dy, 0.0]), heading)
    slowest = max(trapezoid_time(abs(float(d)), v, a) for d, v, a in
                  zip(body[:2], LIMITS.max_velocity, LIMITS.max_acceleration, strict=False))
    assert plan.duration_s >= slowest - 1e-9


def test_a_re_plan_while_moving_is_continuous_in_velocity_and_acceleration() -> None:
    generator = ReferenceGenerator(LIMITS, JERK)
    pose = np.zeros(3)
    generator.update(0.0, [2.0, 0.0, 0.0], pose, np.zeros(3), heading=0.0)
    before = generator.sample(0.9)  # accelerating hard, 0.36 m/s
    after = generator.update(0.9, [2.0, 1.0, 0.0], before.pose, before.velocity, heading=0.0)
    assert after.velocity.tolist() == pytest.approx(before.velocity.tolist(), abs=1e-9)
    assert after.acceleration.tolist() == pytest.approx(before.acceleration.tolist(), abs=1e-9)
    assert generator.replans == 0  # a new goal, not a tracking re-plan
    end = generator.sample(30.0)
    assert end.pose.tolist() == [2.0, 1.0, 0.0]


def test_a_plan_from_the_estimate_is_straight_despite_its_velocity_noise() -> None:
    # The estimate at rest reads about 1 mm/s in no particular direction. Kept whole, it
    # makes Ruckig fall back to time synchronisation: this plan itself leaves the segment
    # by 18 mm (19 mm on the plant in the first runs). Only its part along it is kept.
    generator = ReferenceGenerator(LIMITS, JERK)
    noise = np.array([0.001, -0.0015, 0.002])
    goal = np.array([1.0, 0.5, 0.0])
    generator.update(0.0, goal, np.zeros(3), noise, heading=0.0)
    normal = np.array([-0.5, 1.0]) / math.hypot(1.0, 0.5)
    cross = [abs(float(generator.sample(t).pose[:2] @ normal)) for t in np.linspace(0, 4, 200)]
    assert max(cross) < 1e-9
    kept = generator.sample(0.0).velocity
    assert_allclose(kept, goal * float(goal @ noise) / float(goal @ goal))
    curved = SegmentPlan(ReferenceState(np.zeros(3), noise, np.zeros(3)), goal, 0.0, LIMITS,
                         JERK)
    assert max(abs(float(s.pose[:2] @ normal)) for s in samples(curved)) > 0.015


def test_a_plan_from_the_estimate_holds_the_heading_whatever_the_estimated_yaw() -> None:
    # An early yaw estimate is one compass sample: 0.37 deg off on sweep seed 2, where a
    # plan started there swung the robot 0.69 deg. The yaw is the feedback's to correct.
    generator = ReferenceGenerator(LIMITS, JERK)
    heading = 0.3
    goal = np.array([1.0, 0.5, heading])
    pose_hat = np.array([0.0, 0.0, heading - math.radians(0.37)])
    generator.update(0.0, goal, pose_hat, np.array([0.0, 0.0, 0.004]), heading=heading)
    states = [generator.sample(t) for t in np.linspace(0.0, 5.0, 200)]
    assert all(s.pose[2] == heading and s.velocity[2] == 0.0 for s in states)
    assert_allclose(states[-1].pose, goal)


def test_arrived_only_once_the_plan_is_at_rest_at_the_goal() -> None:
    generator = ReferenceGenerator(LIMITS, JERK)
    assert not generator.arrived(0.0)  # nothing planned
    generator.update(1.0, [1.0, 0.0, 0.0], np.zeros(3), np.zeros(3), heading=0.0)
    duration = trapezoid_time(1.0, 0.4, 0.8) + 0.8 / 8.0
    assert not generator.arrived(1.0 + duration - 0.01)
    assert generator.arrived(1.0 + duration)


def test_a_large_tracking_error_re_plans_from_the_estimate() -> None:
    generator = ReferenceGenerator(LIMITS, JERK, replan_error_m=0.05)
    generator.update(0.0, [1.0, 0.0, 0.0], np.zeros(3), np.zeros(3), heading=0.0)
    pushed = np.array([0.0, 0.2, 0.0])  # held back and pushed 0.2 m aside
    reference = generator.update(1.0, [1.0, 0.0, 0.0], pushed, np.zeros(3), heading=0.0)
    assert generator.replans == 1
    assert reference.pose.tolist() == pushed.tolist()  # starts where the robot is
    # Within the tolerance nothing re-plans.
    generator.update(1.1, [1.0, 0.0, 0.0], generator.sample(1.1).pose + np.array([0.04, 0.0, 0.0]),
                     np.zeros(3), heading=0.0)
    assert generator.replans == 1


def test_yaw_goes_the_short_way_round() -> None:
    plan = SegmentPlan(ReferenceState.at_rest([0, 0, math.radians(170)]),
                       [0.0, 0.0, math.radians(-170)], 0.0, LIMITS, JERK)
    yaws = [float(s.pose[2]) for s in samples(plan)]
    assert max(yaws) == pytest.approx(math.radians(190))  # +20 deg, not -340
    assert min(yaws) == pytest.approx(math.radians(170))


def test_bad_input_is_refused_with_its_name() -> None:
    with pytest.raises(ValueError, match="max_jerk"):
        SegmentPlan(ReferenceState.at_rest([0, 0, 0]), [1, 0, 0], 0.0, LIMITS, (0.0, 8.0, 8.0))
    with pytest.raises(ValueError, match="goal"):
        SegmentPlan(ReferenceState.at_rest([0, 0, 0]), [math.nan, 0, 0], 0.0, LIMITS, JERK)
    with pytest.raises(ValueError, match="no reference planned"):
        ReferenceGenerator(LIMITS, JERK).sample(0.0)


def test_feed_forward_of_the_published_samples() -> None:
    generator = ReferenceGenerator(LIMITS, JERK)
    generator.update(0.0, [1.0, 0.0, 0.0], np.zeros(3), np.zeros(3), heading=0.0)
    states = tuple(generator.sample(0.3 + 0.02 * k) for k in range(6))
    samples = ReferenceSamples(0.02, states)
    dv, accel = samples.feed_forward(0.04)
    assert dv.tolist() == (states[2].velocity - states[0].velocity).tolist()
    assert accel.tolist() == states[2].acceleration.tolist()
    assert samples.feed_forward(5.0)[1].tolist() == states[-1].acceleration.tolist()


def test_reference_message_round_trip() -> None:
    from omni_humanoid_ros.reference_msg import decode_reference, reference_bytes

    generator = ReferenceGenerator(LIMITS, JERK)
    generator.update(0.0, [1.0, 0.5, 0.2], np.zeros(3), np.zeros(3), heading=0.0)
    samples = ReferenceSamples(0.02, tuple(generator.sample(0.5 + 0.02 * k) for k in range(6)))
    stamp, decoded = decode_reference(reference_bytes(12_500_000_000, samples))
    assert stamp == 12_500_000_000 and decoded.spacing_s == pytest.approx(0.02)
    for a, b in zip(samples.states, decoded.states, strict=True):
        assert_allclose(b.pose, a.pose, atol=1e-12)
        assert b.velocity.tolist() == a.velocity.tolist()
        assert b.acceleration.tolist() == a.acceleration.tolist()
    # Cut short, it is refused with the ValueError a loop counts as malformed (rclpy
    # raises RuntimeError, which would end the node).
    with pytest.raises(ValueError, match="not a MultiDOFJointTrajectory"):
        decode_reference(reference_bytes(12_500_000_000, samples)[:40])


def test_a_waypoint_plan_ends_at_the_waypoint_with_its_velocity() -> None:
    passing = waypoint_velocity([0.0, 0.0], [1.0, 0.0], [1.0, 1.0], 0.0, LIMITS, 0.5)
    assert_allclose(passing, [0.2 / math.sqrt(2), 0.2 / math.sqrt(2), 0.0], atol=1e-12)
    plan = SegmentPlan(ReferenceState.at_rest([0, 0, 0]), [1.0, 0.0, 0.0], 0.0, LIMITS, JERK,
                       target_velocity=passing)
    end = plan.sample(plan.duration_s)
    assert end.pose.tolist() == [1.0, 0.0, 0.0]
    assert_allclose(end.velocity, passing)
    # Faster than stopping there; a reversal stops; a straight continuation keeps 0.5 of
    # the speed limit.
    stop = SegmentPlan(ReferenceState.at_rest([0, 0, 0]), [1.0, 0.0, 0.0], 0.0, LIMITS, JERK)
    assert plan.duration_s < stop.duration_s
    assert waypoint_velocity([0, 0], [1, 0], [0, 0], 0.0, LIMITS, 0.5).tolist() == [0, 0, 0]
    assert_allclose(waypoint_velocity([0, 0], [1, 0], [2, 0], 0.0, LIMITS, 0.5), [0.2, 0, 0])
