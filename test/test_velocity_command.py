"""Unit tests of core.velocity_command: validation, the timeout and the ramp to the limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.velocity_command import (
    VelocityCommandFollower,
    VelocityCommandRejectedError,
    validate_twist,
)

LIMITS = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
JERK = (8.0, 8.0, 20.0)


def reason(linear: tuple[float, float, float], angular: tuple[float, float, float],
           frame: str = "") -> str:
    with pytest.raises(VelocityCommandRejectedError) as info:
        validate_twist(linear, angular, frame, LIMITS, 0.1)
    return info.value.reason


def test_a_valid_twist_gives_the_planar_body_velocity() -> None:
    v = validate_twist((0.2, -0.1, 0.0), (0.0, 0.0, 0.3), "base_link", LIMITS, 0.1)
    assert v.tolist() == [0.2, -0.1, 0.3]


def test_within_the_margin_is_clamped_per_axis() -> None:
    v = validate_twist((0.43, -0.44, 0.0), (0.0, 0.0, -1.05), "", LIMITS, 0.1)
    assert v.tolist() == [0.4, -0.4, -1.0]


@pytest.mark.parametrize("linear, angular, expected", [
    ((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), "non_finite"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, math.inf), "non_finite"),
    ((0.0, 0.0, -math.inf), (0.0, 0.0, 0.0), "non_finite"),  # z is checked, not used
    ((0.441, 0.0, 0.0), (0.0, 0.0, 0.0), "out_of_range"),
    ((0.0, -0.45, 0.0), (0.0, 0.0, 0.0), "out_of_range"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 1.11), "out_of_range"),
])
def test_bad_components_are_rejected_with_their_reason(
        linear: tuple[float, float, float], angular: tuple[float, float, float],
        expected: str) -> None:
    assert reason(linear, angular) == expected


def test_a_frame_other_than_base_link_is_rejected() -> None:
    assert reason((0.1, 0.0, 0.0), (0.0, 0.0, 0.0), "odom") == "wrong_frame"
    assert validate_twist((0.1, 0, 0), (0, 0, 0), "base_link", LIMITS, 0.0)[0] == 0.1


def test_a_negative_margin_is_a_programming_error() -> None:
    with pytest.raises(ValueError, match="margin"):
        validate_twist((0, 0, 0), (0, 0, 0), "", LIMITS, -0.1)


def run(follower: VelocityCommandFollower, t0: float, t1: float, dt: float = 0.1
        ) -> list[np.ndarray]:
    out = []
    for k in range(round((t1 - t0) / dt)):
        out.append(follower.step(t0 + (k + 1) * dt, dt).velocity)
    return out


def test_the_ramp_keeps_the_acceleration_and_jerk_limits_and_lands_on_the_command() -> None:
    follower = VelocityCommandFollower(LIMITS, JERK, 5.0)
    follower.command(0.0, [0.4, -0.2, 1.0])
    dt = 0.02
    velocities = [np.zeros(3), *run(follower, 0.0, 1.0, dt)]
    v = np.array(velocities)
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    assert np.all(np.abs(a) <= np.array(LIMITS.max_acceleration) + 1e-9)
    # The jerk limit holds but at the tick that lands on the command, where an
    # acceleration that is not a multiple of j dt leaves a remainder (8.998 here).
    assert np.all(np.abs(j[:-1]) <= np.array(JERK) * 1.125 + 1e-6)
    assert np.sum(np.abs(j) > np.array(JERK) + 1e-6) <= 1
    np.testing.assert_allclose(v[-1], [0.4, -0.2, 1.0], atol=1e-12)
    # 0.4 m/s at 0.8 m/s^2 with a 0.1 s jerk ramp each end: 0.6 s; landed by then.
    first = next(k for k, row in enumerate(v) if row[0] == 0.4) * dt
    assert 0.5 <= first <= 0.62


def test_a_stream_that_stops_ramps_to_rest_after_the_timeout() -> None:
    follower = VelocityCommandFollower(LIMITS, JERK, 0.5)
    dt = 0.02
    for k in range(100):  # 2 s of a 50 Hz stream at 0.2 m/s
        follower.command(k * dt, [0.2, 0.0, 0.0])
        follower.step(k * dt + dt, dt)
    last_command_s = 99 * dt
    t, distance, steps = 100 * dt, 0.0, []
    while follower.engaged:
        out = follower.step(t + dt, dt)
        steps.append((t + dt, out))
        distance += float(out.velocity[0]) * dt
        t += dt
    streaming = [s for s, out in steps if out.streaming]
    assert streaming and max(streaming) <= last_command_s + 0.5 + 1e-9
    assert all(out.velocity[0] == pytest.approx(0.2) for _, out in steps if out.streaming)
    stopped_s = steps[-1][0]
    assert steps[-1][1].finished and steps[-1][1].velocity.tolist() == [0.0, 0.0, 0.0]
    # Rest within the timeout plus the braking time at max_acceleration and one jerk ramp.
    assert stopped_s - last_command_s <= 0.5 + 0.2 / 0.8 + 0.8 / 8.0 + dt
    braking = distance - 0.2 * (0.5 - (t - last_command_s - len(steps) * dt))
    assert distance <= 0.2 * (0.5 + dt) + follower.braking_distance_m(0.2) + 1e-9
    assert braking > 0.0


def test_a_new_command_while_streaming_replaces_the_target() -> None:
    follower = VelocityCommandFollower(LIMITS, JERK, 2.0)
    follower.command(0.0, [0.2, 0.0, 0.0])
    run(follower, 0.0, 1.0)
    follower.command(1.0, [-0.2, 0.0, 0.0])
    v = run(follower, 1.0, 2.0)
    assert v[-1][0] == pytest.approx(-0.2)
    assert all(np.diff([x[0] for x in v]) <= 1e-12)  # straight down, no overshoot


def test_without_a_command_nothing_is_engaged() -> None:
    follower = VelocityCommandFollower(LIMITS, JERK, 0.5)
    out = follower.step(0.1, 0.1)
    assert not out.engaged and out.velocity.tolist() == [0.0, 0.0, 0.0]
    follower.command(0.0, [0.1, 0.0, 0.0])
    follower.release()
    assert not follower.engaged and not follower.streaming(0.1)


@pytest.mark.parametrize("timeout, jerk", [(0.0, JERK), (0.5, (8.0, 0.0, 20.0))])
def test_bad_settings_are_refused(timeout: float, jerk: tuple[float, float, float]) -> None:
    with pytest.raises(ValueError):
        VelocityCommandFollower(LIMITS, jerk, timeout)


def test_a_stream_that_takes_over_ramps_from_the_current_velocity() -> None:
    follower = VelocityCommandFollower(LIMITS, JERK, 0.5)
    follower.command(0.0, [0.0, 0.1, 0.0], current_body=[0.3, 0.0, 0.0])
    v = run(follower, 0.0, 0.2)
    assert 0.2 < v[0][0] < 0.3 and v[0][1] > 0.0  # decelerating from 0.3, not from 0
    follower.command(0.2, [0.0, 0.1, 0.0], current_body=[0.0, 0.0, 0.0])  # ignored now
    assert 0.0 < follower.step(0.3, 0.1).velocity[0] < v[-1][0]  # ramping on, not reset


def test_a_ramp_from_a_tiny_velocity_lands_and_finishes() -> None:
    """A take-over from an estimate's noise-level velocity (1e-5 m/s) must still come
    to rest exactly: the ramp once stalled at 3e-21 m/s, engaged for ever."""
    follower = VelocityCommandFollower(LIMITS, JERK, 0.5)
    follower.command(0.0, [0.2, 0.0, 0.0], current_body=[1e-4, -3e-5, 2e-3])
    t = 0.0
    for _ in range(20):
        t += 0.1
        follower.command(t, [0.2, 0.0, 0.0])
        follower.step(t, 0.1)
    for _ in range(12):  # 0.5 s timeout, 0.35 s of ramp
        t += 0.1
        out = follower.step(t, 0.1)
        if out.finished:
            break
    assert out.finished and not follower.engaged
    assert out.velocity.tolist() == [0.0, 0.0, 0.0]
