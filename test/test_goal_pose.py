"""Unit tests of the goals with a heading (/goal_pose) and the velocity commands' handover
in core.goals and core.goal_driver."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.goal_driver import DriveMode, GoalDriver
from omni_humanoid_core.goals import GoalFollower, GoalRejectedError, Workspace, yaw_of_quaternion
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.reference import ReferenceGenerator
from omni_humanoid_core.route import RouteTracker

LIMITS = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
QUARTER = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))  # yaw +90 deg


def driver(**kwargs: object) -> GoalDriver:
    follower = GoalFollower(Workspace(-5, 5, -5, 5), ConvergenceCriterion(0.0, 0.004))
    return GoalDriver(follower, LIMITS, heading_rad=0.0, route=RouteTracker(),
                      heading_tolerance_rad=0.035, **kwargs)  # type: ignore[arg-type]


def test_yaw_of_quaternion_values() -> None:
    assert yaw_of_quaternion(*QUARTER) == pytest.approx(math.pi / 2)
    assert yaw_of_quaternion(0.0, 0.0, 1.0, 0.0) == pytest.approx(math.pi)
    assert yaw_of_quaternion(0.0, 0.0, -0.5, math.sqrt(0.75)) == pytest.approx(-math.pi / 3)
    # Within the norm tolerance: accepted as it is.
    assert yaw_of_quaternion(0.0, 0.0, 0.0, 1.009) == 0.0


@pytest.mark.parametrize("q, reason", [
    ((0.0, 0.0, 0.0, 1.02), "not_normalised"),
    ((0.0, 0.0, 0.0, 0.0), "not_normalised"),
    ((0.0, 0.0, math.nan, 1.0), "non_finite"),
    ((math.inf, 0.0, 0.0, 1.0), "non_finite"),
])
def test_bad_quaternions_are_rejected(q: tuple[float, float, float, float],
                                      reason: str) -> None:
    with pytest.raises(GoalRejectedError) as info:
        yaw_of_quaternion(*q)
    assert info.value.reason == reason


def test_a_rejected_pose_leaves_the_queue_and_heading_unchanged() -> None:
    d = driver()
    d.append(1.0, 0.0, "odom")
    for args, reason in [((1.0, 1.0, QUARTER, "map"), "wrong_frame"),
                         ((1.0, 1.0, (0, 0, 0, 2.0), "odom"), "not_normalised"),
                         ((9.0, 1.0, QUARTER, "odom"), "outside_workspace"),
                         ((math.nan, 1.0, QUARTER, "odom"), "non_finite")]:
        with pytest.raises(GoalRejectedError) as info:
            d.replace_with_pose(*args)  # type: ignore[arg-type]
        assert info.value.reason == reason
    assert [(g.x, g.y) for g in d.follower.queue.pending] == [(1.0, 0.0)]
    assert d.heading_rad == 0.0


def test_a_pose_goal_replaces_the_queue_and_drives_to_its_heading() -> None:
    d = driver()
    d.append(1.0, 0.0, "odom")
    route = d.follower.route_id
    goal = d.replace_with_pose(0.5, 0.5, QUARTER, "odom")
    assert d.follower.route_id == route + 1 and d.queued == 1
    assert goal.yaw == pytest.approx(math.pi / 2) and d.heading_rad == goal.yaw
    step = d.step(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert step.mode is DriveMode.TRACK
    assert step.target.tolist() == pytest.approx([0.5, 0.5, math.pi / 2])


def test_a_pose_goal_is_reached_only_within_the_heading_tolerance() -> None:
    d = driver()
    d.replace_with_pose(0.5, 0.5, QUARTER, "odom")
    d.step(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    at_goal = [0.5, 0.5, math.pi / 2 - 0.05]  # position reached, heading 2.9 deg off
    assert d.step(0.1, at_goal, [0.0, 0.0, 0.0]).reached is None
    reached = d.step(0.2, [0.5, 0.5, math.pi / 2 - 0.03], [0.0, 0.0, 0.0]).reached
    assert reached is not None and reached.yaw == pytest.approx(math.pi / 2)
    # Held afterwards at the goal's heading.
    assert d.step(0.3, [0.5, 0.5, math.pi / 2], [0.0, 0.0, 0.0]).target[2] == pytest.approx(
        math.pi / 2)


def test_points_keep_the_held_heading() -> None:
    d = driver()
    d.append(1.0, 0.0, "odom")
    step = d.step(0.0, [0.0, 0.0, 0.3], [0.0, 0.0, 0.0])
    assert step.target.tolist() == [1.0, 0.0, 0.0]
    assert d.step(0.1, [1.0, 0.0, 0.3], [0.0, 0.0, 0.0]).reached is not None  # yaw unchecked


def test_the_reference_plans_x_y_and_yaw_to_the_pose() -> None:
    reference = ReferenceGenerator(LIMITS, (8.0, 8.0, 20.0), 0.05)
    d = driver(reference=reference)
    d.replace_with_pose(0.5, 0.0, QUARTER, "odom")
    d.step(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    end = reference.sample(60.0)
    assert end.pose.tolist() == pytest.approx([0.5, 0.0, math.pi / 2], abs=1e-9)
    middle = reference.sample(0.5)
    assert 0.0 < middle.pose[0] < 0.5 and 0.0 < middle.pose[2] < math.pi / 2


def test_cancel_and_hand_back_keep_station_at_the_new_heading() -> None:
    d = driver()
    d.append(1.0, 0.0, "odom")
    d.step(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    d.cancel()
    assert d.queued == 0 and d.follower.hold is None
    d.hand_back(0.7)
    step = d.step(0.1, [0.3, 0.2, 0.7], [0.0, 0.0, 0.0])
    assert step.mode is DriveMode.TRACK and step.target.tolist() == [0.3, 0.2, 0.7]
    with pytest.raises(ValueError):
        d.hand_back(math.nan)
    np.testing.assert_allclose(d.step(0.2, [0.31, 0.2, 0.7], [0.0, 0.0, 0.0]).target,
                               [0.3, 0.2, 0.7])
