"""Cascade laws (Props. 5-7, Table 1, eq 46) on a small numpy plant defined in this test."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from omni_humanoid_core.acceleration_loop import AccelerationLoop
from omni_humanoid_core.cascade import FeedbackForm
from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.kinematics import (
    BaseKinematics,
    rotate_body_to_world,
    rotate_world_to_body,
    wrap_angle,
)
from omni_humanoid_core.limits import AxisLimits, LimitMode, scale_to_limits
from omni_humanoid_core.position_loop import PositionLoop
from omni_humanoid_core.velocity_loop import VelocityLoop

KIN = BaseKinematics.from_parameters(
    wheel_angles_rad=np.radians([45.0, 135.0, 225.0, 315.0]), wheel_radius_m=0.05,
    wheel_center_distance_m=0.25, roller_angle_rad=math.radians(45.0),
)
LIMITS = AxisLimits(max_velocity=(0.4, 0.4, 1.0), max_acceleration=(0.8, 0.8, 2.0))
SIM_DT = 0.001


@dataclass
class WheelPlant:
    """Ideal mecanum base: wheel rates follow commands with a first-order motor lag."""

    pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    wheel_rates: np.ndarray = field(default_factory=lambda: np.zeros(4))
    wheel_angles: np.ndarray = field(default_factory=lambda: np.zeros(4))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel: np.ndarray = field(default_factory=lambda: np.zeros(3))
    motor_tau_s: float = 0.01

    def step(self, wheel_cmd: np.ndarray, dt: float) -> None:
        self.wheel_rates += (wheel_cmd - self.wheel_rates) * dt / self.motor_tau_s
        self.wheel_angles = self.wheel_angles + self.wheel_rates * dt
        velocity = rotate_body_to_world(KIN.forward(self.wheel_rates), float(self.pose[2]))
        self.accel = (velocity - self.velocity) / dt
        self.velocity = velocity
        self.pose = self.pose + velocity * dt


def run_cascade(
    goal: tuple[float, float, float],
    *,
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rates_hz: tuple[float, float, float] = (10.0, 50.0, 250.0),
    tau_position: float = 0.8,
    tau_velocity: float = 0.15,
    accel_gain: float = 0.3,
    duration_s: float = 12.0,
    limits: AxisLimits = LIMITS,
    form: FeedbackForm = FeedbackForm.HORIZON,
    decel_fraction: float = 0.7,
) -> tuple[WheelPlant, list[np.ndarray], float]:
    """Nested loops at their own rates with zero-order hold; returns plant, path, peak cmd."""
    plant = WheelPlant(pose=np.array(start, dtype=float))
    position = PositionLoop(KIN, limits, horizon_s=tau_position, decel_fraction=decel_fraction,
                            feedback_form=form)
    velocity = VelocityLoop(KIN, limits, horizon_s=tau_velocity, feedback_form=form)
    acceleration = AccelerationLoop(KIN, limits, accel_gain=accel_gain)
    periods = [1.0 / r for r in rates_hz]
    next_tick = [0.0, 0.0, 0.0]
    wheel_rate_ref = np.zeros(4)
    accel_ref = np.zeros(3)
    wheel_cmd = np.zeros(4)
    path = []
    peak = 0.0
    steps = int(duration_s / SIM_DT)
    for i in range(steps):
        t = i * SIM_DT
        if t >= next_tick[0] - 1e-9:
            out = position.update(goal, plant.pose, plant.wheel_angles, periods[0])
            wheel_rate_ref = out.wheel_rate_ref
            next_tick[0] += periods[0]
        if t >= next_tick[1] - 1e-9:
            _, accel_ref = velocity.update(wheel_rate_ref, plant.velocity, float(plant.pose[2]),
                                           dt=periods[1])
            next_tick[1] += periods[1]
        if t >= next_tick[2] - 1e-9:
            wheel_cmd, _ = acceleration.update(
                accel_ref, plant.accel, float(plant.pose[2]), periods[2])
            peak = max(peak, float(np.max(np.abs(wheel_cmd))))
            next_tick[2] += periods[2]
        plant.step(wheel_cmd, SIM_DT)
        path.append(plant.pose.copy())
    return plant, path, peak


def cross_track(path: list[np.ndarray], a: np.ndarray, b: np.ndarray) -> float:
    d = (b - a) / np.linalg.norm(b - a)
    pts = np.array(path)[:, :2] - a
    return float(np.max(np.abs(pts[:, 0] * d[1] - pts[:, 1] * d[0])))


def test_nested_cascade_converges_on_a_straight_segment() -> None:
    plant, path, peak = run_cascade((1.0, 0.5, 0.0))
    assert np.linalg.norm(plant.pose[:2] - [1.0, 0.5]) < 1e-3
    assert cross_track(path, np.zeros(2), np.array([1.0, 0.5])) < 1e-3
    assert abs(plant.pose[2]) < 1e-6
    # No overshoot past the goal along the segment.
    along = np.array(path)[:, :2] @ (np.array([1.0, 0.5]) / math.hypot(1.0, 0.5))
    assert along.max() < math.hypot(1.0, 0.5) + 2e-3
    # Wheel-speed command within what the velocity limit implies.
    v_max_wheel = float(np.max(np.abs(KIN.inverse_matrix @ [0.4, 0.4, 0.0])))
    assert peak <= v_max_wheel * 1.01


def test_cascade_respects_velocity_and_acceleration_limits() -> None:
    plant, path, _ = run_cascade((2.0, 0.0, 0.0), duration_s=10.0)
    vel = np.diff(np.array(path), axis=0) / SIM_DT
    assert np.max(np.abs(vel[:, 0])) <= 0.4 * 1.01
    # The command is held for one 4 ms acceleration-loop period; averaged over that
    # period the plant's acceleration stays within the limit (within the staircase
    # ripple the 10 ms motor lag leaves, about T / (2 tau) = 20 % instantaneously).
    acc = np.diff(vel[::4], axis=0) / (4 * SIM_DT)
    assert np.max(np.abs(acc[:, 0])) <= 0.8 * 1.02
    assert np.linalg.norm(plant.pose[:2] - [2.0, 0.0]) < 2e-3


def test_cross_track_term_returns_to_the_segment_after_a_push() -> None:
    # A 5 cm sideways offset half-way along the segment: the plain goal error heads for
    # the goal from the offset point (the path bends and meets the segment only at the
    # goal); the cross-track term brings the robot back onto the segment first.
    goal = np.array([2.0, 0.0, 0.0])
    results = {}
    for horizon in (None, 0.3):
        loop = PositionLoop(KIN, LIMITS, horizon_s=0.8, cross_track_horizon_s=horizon)
        pose = np.array([1.0, 0.05, 0.0])
        for _ in range(8):  # 0.8 s with an ideal velocity servo
            out = loop.update(goal, pose, np.zeros(4), 0.1, segment_start=(0.0, 0.0))
            pose = pose + out.velocity_ref_world * 0.1
        results[horizon] = abs(pose[1])
    assert results[0.3] < 0.3 * results[None]
    assert results[None] > 0.02  # without it most of the offset is still there


def test_heading_is_held_from_a_rotated_start() -> None:
    # Start at yaw 30 deg with the heading reference at 30 deg: the segment stays straight
    # in odom, which needs the world-to-body rotation in every loop.
    yaw = math.radians(30.0)
    plant, path, _ = run_cascade((1.0, 1.0, yaw), start=(0.0, 0.0, yaw))
    assert np.linalg.norm(plant.pose[:2] - [1.0, 1.0]) < 1e-3
    assert cross_track(path, np.zeros(2), np.array([1.0, 1.0])) < 1e-3
    assert abs(wrap_angle(float(plant.pose[2]) - yaw)) < 1e-4


def test_the_limits_bind_along_the_body_axes_at_45_deg() -> None:
    # The limits are the base's. Heading 45 deg, a segment along odom x: each body axis
    # carries 1/sqrt(2) of the motion, so the robot may cruise at 0.4 sqrt(2) = 0.566 m/s
    # along odom x (limited per odom axis it was held to 0.4 m/s).
    yaw = math.radians(45.0)
    plant, path, _ = run_cascade((2.0, 0.0, yaw), start=(0.0, 0.0, yaw), duration_s=10.0)
    poses = np.array(path)
    vel = np.diff(poses, axis=0) / SIM_DT
    body = np.array([rotate_world_to_body(v, float(p[2])) for v, p in zip(vel, poses[1:],
                                                                         strict=True)])
    assert np.max(np.abs(body[:, :2])) <= 0.4 * 1.01
    assert np.max(vel[:, 0]) > 0.4 * math.sqrt(2.0) * 0.99
    assert np.linalg.norm(plant.pose[:2] - [2.0, 0.0]) < 2e-3


def test_literal_one_period_horizon_overshoots_the_goal() -> None:
    # The literal reading of feedbacks 1 and 2 (tau = one loop period, step 3 gain 1)
    # overshoots the goal by more than the 1 cm tolerance even on this ideal plant
    # (measured: 14 mm), while the default horizons do not overshoot at all: the evidence
    # for the horizons (docs/equations.md).
    _, path, _ = run_cascade(
        (1.0, 0.5, 0.0), tau_position=0.1, tau_velocity=0.02, accel_gain=1.0, duration_s=12.0)
    along = np.array(path)[:, :2] @ (np.array([1.0, 0.5]) / math.hypot(1.0, 0.5))
    assert along.max() - math.hypot(1.0, 0.5) > 0.01


def test_literal_loops_without_limits_converge_on_the_ideal_plant() -> None:
    # Table 1 with the horizon form at one period, lambda = 1 and no limits at all (the
    # paper has none): on this ideal plant the loops converge (within 1 cm after 0.39 s),
    # with a 60 mm overshoot and a 596 rad/s wheel command, 20 times the robot's 30 rad/s
    # motor limit. What a real plant does with that is docs/ablation.md's question.
    no_limits = AxisLimits(LIMITS.max_velocity, LIMITS.max_acceleration, LimitMode.NONE)
    plant, path, peak = run_cascade(
        (1.0, 0.5, 0.0), tau_position=0.1, tau_velocity=0.02, accel_gain=1.0,
        limits=no_limits, decel_fraction=0.0, duration_s=12.0)
    assert np.linalg.norm(plant.pose[:2] - [1.0, 0.5]) < 1e-6
    along = np.array(path)[:, :2] @ (np.array([1.0, 0.5]) / math.hypot(1.0, 0.5))
    assert 0.05 < along.max() - math.hypot(1.0, 0.5) < 0.07
    assert peak > 500.0


def test_printed_feedbacks_never_move_the_robot_from_rest() -> None:
    # As printed, feedbacks 1 and 2 differentiate observations only: at rest they are
    # zero whatever the goal, so step 1's goal error never reaches the wheels.
    plant, _, peak = run_cascade((1.0, 0.5, 0.0), tau_position=0.1, tau_velocity=0.02,
                                 accel_gain=1.0, form=FeedbackForm.PRINTED, duration_s=3.0)
    assert peak == 0.0
    assert_allclose(plant.pose, 0.0)


def test_printed_feedback_1_is_twice_the_observed_wheel_rate() -> None:
    # (3 x_t - 4 x_{t-1} + x_{t-2}) / dt of poses moving at 0.2 m/s along x: the printed
    # dt (not 2 dt) doubles the observed rate, whatever the goal.
    loop = PositionLoop(KIN, LIMITS, horizon_s=0.1, decel_fraction=0.0,
                        feedback_form=FeedbackForm.PRINTED)
    rates = [loop.update((5.0, -3.0, 0.0), (0.02 * k, 0.0, 0.0), np.zeros(4), 0.1)
             .wheel_rate_ref for k in range(3)]
    assert_allclose(rates[0], 0.0)
    assert_allclose(rates[2], KIN.inverse((0.4, 0.0, 0.0)), atol=1e-12)


def test_printed_feedback_2_is_twice_the_observed_acceleration() -> None:
    loop = VelocityLoop(KIN, LIMITS, horizon_s=0.02, feedback_form=FeedbackForm.PRINTED)
    accel = [loop.update(KIN.inverse((0.3, 0.0, 0.0)), (0.01 * k, 0.0, 0.0), 0.0, dt=0.02)[1]
             for k in range(3)]
    assert_allclose(accel[1], 0.0)
    assert_allclose(accel[2], (0.8, 0.0, 0.0), atol=1e-12)  # 2 x 0.5 m/s^2, then limited
    with pytest.raises(ValueError, match="dt"):
        loop.update(np.zeros(4), np.zeros(3), 0.0)


def test_feedback_3_is_the_trapezoid_integral_of_the_commands() -> None:
    # Feedback 3 (eq 25): the velocity command is the running trapezoid of step 4's
    # acceleration commands, value by value.
    loop = AccelerationLoop(KIN, LIMITS, accel_gain=0.3)
    dt, commands, expected = 0.004, [np.zeros(3)], np.zeros(3)
    for _ in range(25):
        _, cmd = loop.update((0.5, -0.2, 0.0), commands[-1], 0.0, dt)
        expected = expected + 0.5 * dt * (cmd + commands[-1])
        commands.append(cmd)
        assert_allclose(loop.velocity_cmd, expected, atol=1e-15)
    assert loop.velocity_cmd[0] == pytest.approx(0.5 * 25 * dt, rel=0.2)


def test_a_plant_that_does_not_follow_cannot_wind_the_velocity_command_up() -> None:
    # The start-up lurch: the loop commands, the plant (its /wheel_cmd not yet matched)
    # stays still. Unbounded, the integral runs to the velocity limit in half a second,
    # and the robot lurches at that speed once the commands arrive; bounded, it stays
    # within the margin of the observed (zero) velocity.
    margin = np.array([0.1, 0.1, 0.25])
    free = AccelerationLoop(KIN, LIMITS, accel_gain=0.3)
    bounded = AccelerationLoop(KIN, LIMITS, accel_gain=0.3, windup_margin=margin)
    for _ in range(250):  # 1 s at 250 Hz, asking 0.8 m/s^2 along x and 2 rad/s^2 of yaw
        wheels_free, _ = free.update((0.8, 0.0, 2.0), np.zeros(3), 0.0, 0.004, np.zeros(3))
        wheels, _ = bounded.update((0.8, 0.0, 2.0), np.zeros(3), 0.0, 0.004, np.zeros(3))
    assert_allclose(free.velocity_cmd, [0.4, 0.0, 1.0], atol=1e-9)  # the velocity limits
    assert_allclose(np.abs(bounded.velocity_cmd), margin * [1, 0, 1], atol=1e-12)
    assert np.max(np.abs(wheels)) < 0.3 * np.max(np.abs(wheels_free))


def test_the_wind_up_bound_changes_nothing_while_the_plant_follows() -> None:
    # Within the margin the bound is inactive: the same commands to the last bit.
    free = AccelerationLoop(KIN, LIMITS, accel_gain=0.3)
    bounded = AccelerationLoop(KIN, LIMITS, accel_gain=0.3, windup_margin=(0.1, 0.1, 0.25))
    v_hat = np.zeros(3)
    for k in range(200):
        a_ref = (0.6 * math.sin(k / 20), -0.4, 1.5 * math.cos(k / 30))
        expected = free.update(a_ref, np.zeros(3), 0.1, 0.004)
        got = bounded.update(a_ref, np.zeros(3), 0.1, 0.004, v_hat)
        assert all(np.array_equal(e, g) for e, g in zip(expected, got, strict=True))
        v_hat = bounded.velocity_cmd - 0.02  # a plant 0.02 behind the command
    with pytest.raises(ValueError, match="windup_margin must be positive"):
        AccelerationLoop(KIN, LIMITS, accel_gain=0.3, windup_margin=(0.1, 0.0, 0.25))


def test_limit_modes() -> None:
    v = [0.8, 0.2, 0.0]
    bound = LIMITS.max_velocity
    assert_allclose(LIMITS.apply(v, bound), [0.4, 0.1, 0.0])  # scale keeps the direction
    clip = AxisLimits(LIMITS.max_velocity, LIMITS.max_acceleration, LimitMode.CLIP)
    assert_allclose(clip.apply(v, bound), [0.4, 0.2, 0.0])  # clip bends it
    none = AxisLimits(LIMITS.max_velocity, LIMITS.max_acceleration, LimitMode.NONE)
    assert_allclose(none.apply(v, bound), v)


def test_position_loop_alone_with_ideal_velocity_tracking() -> None:
    # Each loop on its own: the position loop with a plant that moves exactly at the
    # reference converges geometrically (rate 1 - dt/tau after the limits release).
    loop = PositionLoop(KIN, LIMITS, horizon_s=0.8)
    pose = np.zeros(3)
    for _ in range(300):
        out = loop.update((0.5, -0.3, 0.2), pose, np.zeros(4), 0.1)
        pose = pose + out.velocity_ref_world * 0.1
    assert_allclose(pose, [0.5, -0.3, 0.2], atol=1e-4)


def test_velocity_loop_alone_closes_velocity_error() -> None:
    loop = VelocityLoop(KIN, LIMITS, horizon_s=0.15)
    target = np.array([0.3, -0.1, 0.5])
    rate_ref = KIN.inverse(target)
    v = np.zeros(3)
    for _ in range(200):  # 50 Hz, ideal integrator plant
        _, accel = loop.update(rate_ref, v, 0.0)
        v = v + accel * 0.02
    assert_allclose(v, target, atol=1e-4)


def test_acceleration_loop_alone_tracks_acceleration() -> None:
    loop = AccelerationLoop(KIN, LIMITS, accel_gain=0.3)
    a_ref = np.array([0.5, 0.2, 0.0])
    a_meas = np.zeros(3)
    for _ in range(100):  # measured acceleration lags the command by one tick
        _, cmd = loop.update(a_ref, a_meas, 0.0, 0.004)
        a_meas = cmd
    assert_allclose(a_meas, a_ref, atol=1e-4)
    # The integrated velocity command equals the integral of the command.
    assert loop.velocity_cmd[0] > 0.0


@pytest.mark.parametrize(("gain", "late", "root"), [
    (1.0, 1, 0.0), (0.1, 1, 0.9), (0.05, 1, 0.95),  # z = 1 - lambda
    (1.0, 2, 1.0), (0.1, 2, 0.8873), (0.05, 2, 0.9472),  # z^2 - z + lambda = 0
])
def test_step_3_decays_as_its_characteristic_root(gain: float, late: int, root: float) -> None:
    # docs/equations.md "Why it converges": with the measured acceleration the answer to
    # the command of the tick before, step 3's error decays as z = 1 - lambda; one tick
    # later still, as the slow root of z^2 - z + lambda, which is marginal (|z| = 1,
    # oscillating at a sixth of the rate) for the literal lambda = 1.
    unlimited = AxisLimits((0.4, 0.4, 1.0), (100.0, 100.0, 100.0))
    loop = AccelerationLoop(KIN, unlimited, accel_gain=gain)
    sent, errors = [np.zeros(3)] * late, []
    for _ in range(60):
        _, cmd = loop.update((0.5, 0.0, 0.0), sent[-late], 0.0, 0.004)
        sent.append(cmd)
        errors.append(abs(0.5 - cmd[0]))
    envelope = [max(errors[k:k + 6]) for k in (30, 48)]  # 6 ticks: one period at lambda 1
    if root == 0.0:
        assert envelope == [0.0, 0.0]  # deadbeat
    else:
        assert envelope[1] / envelope[0] == pytest.approx(root ** 18, rel=0.02)


def test_unmeasured_yaw_acceleration_relaxes_to_the_reference() -> None:
    # With no yaw-acceleration measurement (always 0), step 3 must not integrate the
    # never-closing error: the yaw command settles at the reference.
    loop = AccelerationLoop(KIN, LIMITS, accel_gain=0.3, measured_axes=(True, True, False))
    for _ in range(200):
        _, cmd = loop.update((0.0, 0.0, 0.5), np.zeros(3), 0.0, 0.004)
    assert cmd[2] == pytest.approx(0.5, abs=1e-6)
    literal = AccelerationLoop(KIN, LIMITS, accel_gain=0.3)
    for _ in range(200):
        _, cmd = literal.update((0.0, 0.0, 0.5), np.zeros(3), 0.0, 0.004)
    assert cmd[2] == pytest.approx(LIMITS.max_acceleration[2])  # wound up to the limit


def test_acceleration_loop_limits_and_reset() -> None:
    loop = AccelerationLoop(KIN, LIMITS, accel_gain=1.0)
    _, cmd = loop.update((5.0, 0.0, 0.0), np.zeros(3), 0.0, 0.004)
    assert abs(cmd[0]) <= 0.8 + 1e-12
    loop.reset()
    assert_allclose(loop.velocity_cmd, 0.0)
    assert_allclose(loop.wheel_accel, 0.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_inputs_rejected(bad: float) -> None:
    with pytest.raises(ValueError, match="finite"):
        PositionLoop(KIN, LIMITS, 0.8).update((bad, 0, 0), np.zeros(3), np.zeros(4), 0.1)
    with pytest.raises(ValueError, match="finite"):
        VelocityLoop(KIN, LIMITS, 0.15).update(np.zeros(4), (0, bad, 0), 0.0)
    with pytest.raises(ValueError, match="finite"):
        AccelerationLoop(KIN, LIMITS, 0.3).update(np.zeros(3), np.zeros(3), bad, 0.004)
    with pytest.raises(ValueError, match="dt"):
        AccelerationLoop(KIN, LIMITS, 0.3).update(np.zeros(3), np.zeros(3), 0.0, 0.0)


def test_bad_limits_and_gains_rejected() -> None:
    with pytest.raises(ValueError, match="max_velocity"):
        AxisLimits(max_velocity=(0.4, 0.0, 1.0), max_acceleration=(1, 1, 1))
    with pytest.raises(ValueError, match="accel_gain"):
        AccelerationLoop(KIN, LIMITS, accel_gain=1.5)
    with pytest.raises(ValueError, match="horizon"):
        VelocityLoop(KIN, LIMITS, horizon_s=0.0)


@settings(max_examples=100, deadline=None)
@given(st.tuples(*[st.floats(-10, 10)] * 3), st.floats(-math.pi, math.pi),
       st.sampled_from(list(LimitMode)))
def test_apply_at_heading_limits_the_body_components(
        vec: tuple[float, float, float], yaw: float, mode: LimitMode) -> None:
    limits = AxisLimits(LIMITS.max_velocity, LIMITS.max_acceleration, mode)
    out = limits.apply_at_heading(vec, limits.max_velocity, yaw)
    # In base_link it is exactly apply's result; at heading 0 the frames are one.
    assert_allclose(rotate_world_to_body(out, yaw),
                    limits.apply(rotate_world_to_body(vec, yaw), limits.max_velocity),
                    atol=1e-12)
    assert_allclose(limits.apply_at_heading(vec, limits.max_velocity, 0.0),
                    limits.apply(vec, limits.max_velocity), atol=0.0)
    if mode is not LimitMode.NONE:
        assert np.all(np.abs(rotate_world_to_body(out, yaw))
                      <= np.array(limits.max_velocity) + 1e-12)


@settings(max_examples=100, deadline=None)
@given(st.tuples(*[st.floats(-10, 10)] * 3))
def test_scale_to_limits_keeps_direction(vec: tuple[float, float, float]) -> None:
    out = scale_to_limits(vec, (0.4, 0.4, 1.0))
    assert np.all(np.abs(out) <= np.array([0.4, 0.4, 1.0]) + 1e-12)
    v = np.array(vec)
    if np.linalg.norm(v) > 1e-9:
        assert_allclose(np.cross(out, v), 0.0, atol=1e-9)
        assert float(out @ v) >= 0.0


def test_convergence_criterion_eq46_with_floor() -> None:
    crit = ConvergenceCriterion(eps_rel=0.01, eps_abs=0.005)
    # ref = (2, 0): threshold 0.005 + 0.02 = 0.025
    assert crit.converged((2.0, 0.0), (1.98, 0.0))
    assert not crit.converged((2.0, 0.0), (1.97, 0.0))
    # A zero reference (goal at the origin) uses the floor instead of dividing by zero.
    assert crit.converged((0.0, 0.0), (0.004, 0.0))
    assert not crit.converged((0.0, 0.0), (0.006, 0.0))
    # Eq 46 as printed (no floor): relative only, never met for a zero reference.
    printed = ConvergenceCriterion(eps_rel=0.005, eps_abs=0.0)
    assert printed.converged((2.0, 0.0), (1.991, 0.0))
    assert not printed.converged((2.0, 0.0), (1.989, 0.0))
    assert not printed.converged((0.0, 0.0), (0.0, 0.0))
    with pytest.raises(ValueError):
        ConvergenceCriterion(eps_rel=0.0, eps_abs=0.0)


def test_wrap_angle() -> None:
    assert wrap_angle(math.radians(181.0)) == pytest.approx(math.radians(-179.0))
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_position_loop_on_the_reference_passes_its_velocity_through() -> None:
    # At the reference's pose the feedback is zero, so the loop asks for the reference's
    # velocity exactly, even where the approach limit would have braked (0.01 m from it).
    loop = PositionLoop(KIN, LIMITS, horizon_s=0.3)
    feed_forward = np.array([0.3, -0.1, 0.0])
    pose = np.array([0.99, 0.0, 0.0])
    out = loop.update(pose, pose, np.zeros(4), 0.1, feed_forward=feed_forward)
    assert_allclose(out.velocity_ref_world, feed_forward, atol=1e-12)
    # 5 mm behind the reference: 5 mm / 0.3 s = 16.7 mm/s more along x.
    out = loop.update(pose + np.array([0.005, 0.0, 0.0]), pose, np.zeros(4), 0.1,
                      feed_forward=feed_forward)
    assert_allclose(out.velocity_ref_world, feed_forward + np.array([0.005 / 0.3, 0, 0]),
                    atol=1e-12)


def test_velocity_loop_adds_the_reference_feed_forward() -> None:
    loop = VelocityLoop(KIN, LIMITS, horizon_s=0.15)
    v_hat = np.array([0.2, 0.0, 0.0])
    rate_ref = KIN.inverse(v_hat)  # the position loop asks for what the robot does
    velocity_ref, accel_ref = loop.update(rate_ref, v_hat, 0.0, np.array([0.01, 0, 0]),
                                          np.array([0.5, 0.0, 0.0]))
    assert_allclose(velocity_ref, [0.21, 0.0, 0.0], atol=1e-12)
    assert_allclose(accel_ref, [0.5 + 0.01 / 0.15, 0.0, 0.0], atol=1e-12)
    plain_v, plain_a = loop.update(rate_ref, v_hat, 0.0)
    assert_allclose(plain_v, v_hat, atol=1e-12)
    assert_allclose(plain_a, np.zeros(3), atol=1e-12)
