"""Tests of the arm kinematics (eqs 1-8) and the Prop. 1 solver."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from omni_humanoid_core.arm_kinematics import (
    UnreachableTargetError,
    check_reachable,
    closest_reachable_point,
    forward_kinematics,
    forward_kinematics_motor,
    jacobian,
    jacobian_dot,
    joint_from_motor,
    motor_from_joint,
    motor_jacobian,
    reach_radii,
)
from omni_humanoid_core.arm_motion import (
    ArmMotion,
    ArmTargetRejectedError,
    solve_arm_target,
)
from omni_humanoid_core.robot_config import ArmGeometry, load_robot_config

ARM = load_robot_config().arms
LENGTHS = ARM.link_lengths_m
GEARS = np.asarray(ARM.gear_ratios)
LOW, HIGH = np.asarray(ARM.joint_limits_rad).T

angle = st.floats(-math.pi, math.pi)
length = st.floats(0.05, 0.5)
ratio = st.floats(0.2, 3.0)
angles3 = st.tuples(angle, angle, angle)
unit = st.floats(0.0, 1.0)


def _in_limits(fractions: tuple[float, float, float]) -> np.ndarray:
    return LOW + np.asarray(fractions) * (HIGH - LOW)


def _central_difference(
    f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float = 1e-6
) -> np.ndarray:
    """Jacobian of f at x; column i is d f / d x_i."""
    columns: list[np.ndarray] = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = h
        columns.append((f(x + dx) - f(x - dx)) / (2 * h))
    return np.stack(columns, axis=-1)


def test_forward_kinematics_worked_examples() -> None:
    assert_allclose(forward_kinematics([0.0, 0.0, 0.0], LENGTHS), [0.57, 0.0])
    assert_allclose(forward_kinematics([0.0, math.pi / 2, 0.0], LENGTHS), [0.25, 0.32], atol=1e-12)
    assert_allclose(
        forward_kinematics([-math.pi / 2, 0.0, math.pi / 2], LENGTHS), [0.10, -0.47], atol=1e-12
    )


@settings(max_examples=60, deadline=None)
@given(theta=angles3, lengths=st.tuples(length, length, length))
def test_jacobian_matches_finite_differences_in_theta(
    theta: tuple[float, float, float], lengths: tuple[float, float, float]
) -> None:
    x = np.asarray(theta)
    numeric = _central_difference(lambda q: forward_kinematics(q, lengths), x)
    assert_allclose(jacobian(x, lengths), numeric, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(phi=angles3, gears=st.tuples(st.just(1.0), ratio, ratio))
def test_motor_jacobian_matches_finite_differences_in_phi(
    phi: tuple[float, float, float], gears: tuple[float, float, float]
) -> None:
    x = np.asarray(phi)
    numeric = _central_difference(lambda p: forward_kinematics_motor(p, LENGTHS, gears), x)
    assert_allclose(motor_jacobian(x, LENGTHS, gears), numeric, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(
    theta0=angles3,
    rate=st.tuples(*[st.floats(-2.0, 2.0)] * 3),
    accel=st.tuples(*[st.floats(-2.0, 2.0)] * 3),
    t=st.floats(0.0, 1.0),
)
def test_jacobian_dot_along_a_trajectory(
    theta0: tuple[float, float, float],
    rate: tuple[float, float, float],
    accel: tuple[float, float, float],
    t: float,
) -> None:
    q0, w, a = np.asarray(theta0), np.asarray(rate), np.asarray(accel)

    def theta(time: float) -> np.ndarray:
        return q0 + w * time + 0.5 * a * time**2

    theta_dot = w + a * t
    h = 1e-5
    numeric_j_dot = (jacobian(theta(t + h), LENGTHS) - jacobian(theta(t - h), LENGTHS)) / (2 * h)
    j_dot = jacobian_dot(theta(t), theta_dot, LENGTHS)
    assert_allclose(j_dot, numeric_j_dot, atol=1e-6)
    # eq. (8): hand acceleration = J theta_ddot + J_dot theta_dot
    h = 1e-4
    fk = [forward_kinematics(theta(t + k * h), LENGTHS) for k in (-1, 0, 1)]
    numeric_accel = (fk[2] - 2 * fk[1] + fk[0]) / h**2
    assert_allclose(jacobian(theta(t), LENGTHS) @ a + j_dot @ theta_dot, numeric_accel, atol=1e-4)


def test_gear_ratios_enter_the_kinematics() -> None:
    assert GEARS[0] == 1.0 and GEARS[1] != 1.0 and GEARS[2] != 1.0  # 24/32 and 20/40
    phi = np.array([0.3, 0.8, -0.6])
    theta = joint_from_motor(phi, GEARS)
    assert_allclose(theta, [0.3, 0.8 * 24 / 32, -0.6 * 20 / 40])
    assert_allclose(motor_from_joint(theta, GEARS), phi)
    hand = forward_kinematics_motor(phi, LENGTHS, GEARS)
    assert_allclose(hand, forward_kinematics(theta, LENGTHS))
    assert not np.allclose(hand, forward_kinematics(phi, LENGTHS))
    assert_allclose(motor_jacobian(phi, LENGTHS, GEARS), jacobian(theta, LENGTHS) * GEARS)


@settings(max_examples=40, deadline=None)
@given(goal=st.tuples(unit, unit, unit), start=st.tuples(unit, unit, unit))
def test_solver_reaches_reachable_targets(
    goal: tuple[float, float, float], start: tuple[float, float, float]
) -> None:
    target = forward_kinematics(_in_limits(goal), LENGTHS)  # reachable by construction
    phi = solve_arm_target(target, motor_from_joint(_in_limits(start), GEARS), ARM)
    theta = joint_from_motor(phi, GEARS)
    assert np.all(theta >= LOW) and np.all(theta <= HIGH)
    assert np.hypot(*(forward_kinematics_motor(phi, LENGTHS, GEARS) - target)) < 1e-4


def test_solver_works_in_gear_angles() -> None:
    target = np.array([0.3, 0.2])
    phi = solve_arm_target(target, np.zeros(3), ARM)
    assert_allclose(forward_kinematics(GEARS * phi, LENGTHS), target, atol=1e-4)
    assert np.hypot(*(forward_kinematics(phi, LENGTHS) - target)) > 1e-3  # phi is not theta


def test_targets_beyond_the_reach_raise() -> None:
    with pytest.raises(UnreachableTargetError, match="outside the reach") as info:
        solve_arm_target([0.5, 0.3], np.zeros(3), ARM)
    assert info.value.distance_m == pytest.approx(math.hypot(0.5, 0.3))
    assert info.value.max_reach_m == pytest.approx(0.57)
    assert isinstance(info.value, ValueError)


def test_targets_inside_the_inner_radius_raise() -> None:
    short = dataclasses.replace(ARM, link_lengths_m=(0.4, 0.1, 0.1))
    assert reach_radii(short.link_lengths_m) == pytest.approx((0.2, 0.6))
    with pytest.raises(UnreachableTargetError) as info:
        check_reachable([0.1, 0.0], short.link_lengths_m)
    assert info.value.min_reach_m == pytest.approx(0.2)
    assert info.value.distance_m == pytest.approx(0.1)


def test_targets_kept_out_by_joint_limits_raise() -> None:
    # inside the annulus (inner radius 0), but the elbow and wrist limits cannot fold
    # the hand back to within about 5 cm of the shoulder
    with pytest.raises(UnreachableTargetError, match="no convergence") as info:
        solve_arm_target([0.0, 0.01], np.zeros(3), ARM)
    assert info.value.distance_m == pytest.approx(0.01)


def test_closest_reachable_point() -> None:
    assert_allclose(closest_reachable_point([1.0, 0.0], LENGTHS), [0.57, 0.0])
    assert_allclose(closest_reachable_point([0.6, -0.8], LENGTHS), [0.342, -0.456])
    assert_allclose(closest_reachable_point([0.2, 0.1], LENGTHS), [0.2, 0.1])
    short = (0.4, 0.1, 0.1)
    assert_allclose(closest_reachable_point([0.0, 0.05], short), [0.0, 0.2])
    assert_allclose(closest_reachable_point([0.0, 0.0], short), [0.2, 0.0])
    check_reachable(closest_reachable_point([3.0, 4.0], LENGTHS), LENGTHS)


def test_arm_geometry_is_the_configured_one() -> None:
    assert isinstance(ARM, ArmGeometry)
    assert LENGTHS == (0.25, 0.22, 0.10)


def test_joint_step_towards_is_rate_limited_and_arrives() -> None:
    from omni_humanoid_core.arm_motion import joint_step_towards

    theta = np.zeros(3)
    goal = np.array([0.8, -0.4, 0.2])
    steps = 0
    while not np.allclose(theta, goal):
        nxt = joint_step_towards(theta, goal, 0.05)
        assert np.max(np.abs(nxt - theta)) <= 0.05 + 1e-12
        theta, steps = nxt, steps + 1
    assert steps == 16  # 0.8 rad at 0.05 rad per step
    with pytest.raises(ValueError, match="max_step_rad"):
        joint_step_towards(theta, goal, 0.0)


def test_target_at_full_stretch_is_the_straight_arm() -> None:
    # On the outer boundary (here from the FK of a straight arm, which may round to just
    # past the reach) the solver returns the straight arm, not an error.
    theta = np.array([0.7, 0.0, 0.0])
    target = forward_kinematics(theta, LENGTHS)
    phi = solve_arm_target(target, np.zeros(3), ARM)
    assert_allclose(joint_from_motor(phi, GEARS), theta, atol=1e-12)
    with pytest.raises(UnreachableTargetError, match="outside the reach"):
        solve_arm_target(target * 1.001, np.zeros(3), ARM)


def test_arm_motion_rejects_bad_targets_and_keeps_the_previous_goal() -> None:
    motion = ArmMotion(ARM, gain=0.5, damping_m=0.01, plane_tolerance_m=0.001,
                       arrived_rad=0.002)
    goal = motion.set_target("left_arm", (0.3, 0.0, 0.2), None)
    assert_allclose(forward_kinematics(goal, LENGTHS), [0.3, 0.2], atol=1e-5)
    for arm, point, reason in [("torso", (0.3, 0.0, 0.2), "unknown arm"),
                               ("left_arm", (math.nan, 0.0, 0.2), "non-finite"),
                               ("left_arm", (0.3, 0.01, 0.2), "off the arm's x-z plane"),
                               ("left_arm", (0.9, 0.0, 0.0), "outside the reach")]:
        with pytest.raises(ArmTargetRejectedError, match=reason):
            motion.set_target(arm, point, None)
    assert list(motion.goals) == ["left_arm"]
    assert_allclose(motion.goals["left_arm"], goal)


def test_arm_motion_steps_at_the_joint_speed_limit_until_it_arrives() -> None:
    motion = ArmMotion(ARM, gain=0.5, damping_m=0.01, plane_tolerance_m=0.001,
                       arrived_rad=0.002)
    goal = motion.set_target("right_arm", (0.2, 0.0, -0.3), None)
    theta, dt, steps = np.zeros(3), 0.02, 0
    while motion.moving:
        command = motion.step({"right_arm": theta}, dt)
        if command.arrived:
            ((arm, hand),) = command.arrived
            assert arm == "right_arm" and command.joint_names == ()
            assert_allclose(hand, [0.2, -0.3], atol=0.005)
            break
        assert command.joint_names == ARM.joint_names("right_arm")
        nxt = np.array(command.positions_rad)
        assert np.max(np.abs(nxt - theta)) <= ARM.max_joint_speed_rad_s * dt + 1e-12
        theta, steps = nxt, steps + 1
    assert not motion.moving
    largest = float(np.max(np.abs(goal)))
    assert steps == math.ceil(largest / (ARM.max_joint_speed_rad_s * dt) - 1e-9)
    assert motion.step({}, dt).joint_names == ()  # nothing left to move


def test_solver_converges_for_targets_near_the_straight_arm() -> None:
    """Near the outer boundary a fixed damping made the iteration creep (hypothesis found a
    target at 0.57 m stalling at 1.5e-5 m); every one of these reachable targets converges."""
    rng = np.random.default_rng(7)
    for _ in range(100):
        theta = np.array([rng.uniform(-3.0, 3.0), rng.normal(0.0, 1e-3), rng.normal(0.0, 1e-3)])
        target = forward_kinematics(theta, LENGTHS)
        phi = solve_arm_target(target, np.zeros(3), ARM)
        assert np.hypot(*(forward_kinematics_motor(phi, LENGTHS, GEARS) - target)) < 1e-5
