"""Arm motion: the Prop. 1 law (eq 6) solved for a Cartesian target, and joint stepping.

Pure numpy, on :mod:`~omni_humanoid_core.arm_kinematics`' forward kinematics and
Jacobians. :func:`solve_arm_target` iterates Prop. 1 to the joint angles that put the
hand on a target; :class:`ArmMotion` is what the arm controller node runs: it checks
each target (arm, plane, finiteness, reach), keeps one joint goal per arm, and steps the
joints towards it at the joint speed limit until the arm has arrived.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from omni_humanoid_core.arm_kinematics import (
    REACH_SLACK_M,
    UnreachableTargetError,
    check_reachable,
    forward_kinematics,
    joint_from_motor,
    motor_from_joint,
    motor_jacobian,
    reach_radii,
)
from omni_humanoid_core.checks import FloatArray, check_dt, finite_vector
from omni_humanoid_core.robot_config import ArmGeometry


def _limits(arm: ArmGeometry) -> tuple[FloatArray, FloatArray]:
    limits = np.asarray(arm.joint_limits_rad, dtype=np.float64)
    return limits[:, 0], limits[:, 1]


def _check_options(gain: float, damping_m: float) -> None:
    if not 0.0 < gain <= 1.0:
        raise ValueError(f"gain must be in (0, 1], got {gain}")
    if not math.isfinite(damping_m) or damping_m <= 0.0:
        raise ValueError(f"damping_m must be positive and finite, got {damping_m}")


def _prop1_increment(
    theta: FloatArray,
    target: FloatArray,
    arm: ArmGeometry,
    gain: float,
    damping_m: float,
    max_step_rad: float,
) -> tuple[FloatArray, float]:
    """One Prop. 1 joint increment (rad) and the current position error (m).

    The gear increment is ``gain * J_phi^+ e`` with the damped least-squares inverse. Its
    damping is ``min(damping_m, |e|)``: full far from the target, where it keeps the step
    bounded near the straight-arm singularity, and vanishing at the target, so the last
    millimetres converge like Gauss-Newton instead of creeping (with a fixed 10 mm
    damping, 653 of 1500 reachable targets, most of them near the straight arm, failed to
    converge within the attempts; with this one, none).
    A joint at a limit that the increment would push further is frozen (its Jacobian
    column removed) and the increment recomputed, so the free joints do its share.
    The joint increment is then scaled uniformly so that no joint moves more than
    ``max_step_rad``.
    """
    gears = np.asarray(arm.gear_ratios, dtype=np.float64)
    low, high = _limits(arm)
    error = target - forward_kinematics(theta, arm.link_lengths_m)
    error_m = float(np.hypot(*error))
    damping = min(damping_m, max(error_m, 1e-9))
    j = motor_jacobian(motor_from_joint(theta, gears), arm.link_lengths_m, gears)
    free = np.ones(3, dtype=bool)
    for _ in range(3):
        j_free = j * free
        # eq. (6), Prop. 1, with the damped least-squares inverse J^T (J J^T + lambda^2 I)^-1
        phi_step = gain * j_free.T @ np.linalg.solve(
            j_free @ j_free.T + damping**2 * np.eye(2), error
        )
        step = gears * phi_step  # eqs. (3)-(5): gear increments to joint increments
        blocked = ((theta <= low) & (step < 0.0)) | ((theta >= high) & (step > 0.0))
        if not np.any(blocked & free):
            break
        free &= ~blocked
    largest = float(np.max(np.abs(step)))
    if largest > max_step_rad:
        step *= max_step_rad / largest
    return step, error_m


def _seeds(arm: ArmGeometry) -> list[FloatArray]:
    """Restart configurations: 5 shoulder angles x elbow bent both ways, wrist centred."""
    low, high = _limits(arm)
    span = high - low
    return [
        np.array([shoulder, low[1] + bend * span[1], low[2] + 0.5 * span[2]])
        for shoulder in np.linspace(low[0], high[0], 7)[1:-1]
        for bend in (0.3, 0.7)
    ]


def solve_arm_target(
    target: npt.ArrayLike,
    phi_start: npt.ArrayLike,
    arm: ArmGeometry,
    *,
    gain: float = 0.5,
    damping_m: float = 0.01,
    max_step_rad: float = 0.2,
    tolerance_m: float = 1e-5,
    max_iterations: int = 300,
) -> FloatArray:
    """Iterate the Prop. 1 law (eq 6) until the hand is at ``target``.

    Each iteration is ``phi += gain * J_phi^+ (target - x(phi))``, where ``J_phi^+`` is
    the damped least-squares inverse ``J^T (J J^T + damping^2 I)^-1`` of
    :func:`motor_jacobian` (it stays bounded near the straight-arm singularity). Joints
    at a limit that the step would push further are frozen for that step, the largest
    joint increment is capped at ``max_step_rad``, and the joints are clipped to
    ``arm.joint_limits_rad``.

    The iteration is local: a joint limit can block the way to a solution (for example
    when the shoulder would have to pass its limit to get behind the arm). If the
    attempt from ``phi_start`` fails, it is restarted from ten fixed configurations
    spread over the joint ranges; the first converged one is returned.

    Args:
        target: (2,) hand position (x forward, y up) in m from the shoulder.
        phi_start: (3,) current gear angles, rad.
        arm: link lengths, gear ratios and joint limits.
        gain: step fraction in (0, 1].
        damping_m: lambda in m, positive.
        max_step_rad: largest joint increment per iteration, rad, positive.
        tolerance_m: position error at which to stop, m, positive.
        max_iterations: iterations per attempt, at least 1.

    Returns:
        (3,) gear angles phi in rad that put the hand within ``tolerance_m`` of target,
        with the joint angles inside their limits.

    Raises:
        UnreachableTargetError: if the target is outside the annulus of
            :func:`reach_radii`, or no attempt converges (for example a target near the
            shoulder that the joint limits keep out of reach).
        ValueError: for bad shapes, non-finite inputs or bad options.
    """
    _check_options(gain, damping_m)
    if not (max_step_rad > 0.0 and tolerance_m > 0.0 and max_iterations >= 1):
        raise ValueError(
            "need max_step_rad > 0, tolerance_m > 0 and max_iterations >= 1, got "
            f"{max_step_rad}, {tolerance_m}, {max_iterations}"
        )
    goal = finite_vector(target, 2, "target")
    check_reachable(goal, arm.link_lengths_m)
    low, high = _limits(arm)
    if float(np.hypot(*goal)) >= reach_radii(arm.link_lengths_m)[1] - REACH_SLACK_M:
        # On the outer boundary the only solution is the straight arm, where J is singular
        # along the radius and the damped iteration creeps: take it in closed form.
        straight = np.array([math.atan2(goal[1], goal[0]), 0.0, 0.0])
        if np.all(straight >= low) and np.all(straight <= high):
            return motor_from_joint(straight, arm.gear_ratios)
    start = joint_from_motor(phi_start, arm.gear_ratios)
    best_error_m = math.inf
    starts = [start, *_seeds(arm)]
    for theta_start in starts:
        theta = np.clip(theta_start, low, high)
        for _ in range(max_iterations):
            step, error_m = _prop1_increment(theta, goal, arm, gain, damping_m, max_step_rad)
            if error_m <= tolerance_m:
                return motor_from_joint(theta, arm.gear_ratios)
            theta = np.clip(theta + step, low, high)
        best_error_m = min(best_error_m, error_m)
    inner, outer = reach_radii(arm.link_lengths_m)
    distance = float(np.hypot(*goal))
    raise UnreachableTargetError(
        f"no convergence to the target at {distance:.4f} m from the shoulder (smallest "
        f"error {best_error_m:.2e} m in {len(starts)} attempts of {max_iterations} iterations; "
        f"reach [{inner:.4f}, {outer:.4f}] m, and the joint limits apply)",
        distance_m=distance,
        min_reach_m=inner,
        max_reach_m=outer,
    )


def joint_step_towards(
    theta_measured: npt.ArrayLike, theta_goal: npt.ArrayLike, max_step_rad: float
) -> FloatArray:
    """Next joint command on the way to ``theta_goal``, no joint moving more than ``max_step``.

    The whole step is scaled uniformly, so the joints arrive together. Used by the arm
    controller to follow the joint angles :func:`solve_arm_target` found with Prop. 1.

    Example:
        >>> joint_step_towards([0.0, 0.0, 0.0], [1.0, 0.5, 0.0], 0.1).round(3).tolist()
        [0.1, 0.05, 0.0]

    Raises:
        ValueError: for bad shapes, non-finite inputs or ``max_step_rad <= 0``.
    """
    if not (math.isfinite(max_step_rad) and max_step_rad > 0.0):
        raise ValueError(f"max_step_rad must be positive and finite, got {max_step_rad}")
    theta = finite_vector(theta_measured, 3, "theta_measured")
    step = finite_vector(theta_goal, 3, "theta_goal") - theta
    largest = float(np.max(np.abs(step)))
    if largest > max_step_rad:
        step *= max_step_rad / largest
    return theta + step


class ArmTargetRejectedError(ValueError):
    """An /arm_target that cannot be followed; the message is the reason."""


@dataclass(frozen=True)
class ArmCommand:
    """One step of :meth:`ArmMotion.step`.

    Attributes:
        joint_names: the joints to command (those of the arms still moving).
        positions_rad: their position commands, rad.
        arrived: ``(arm, hand (x, z) m)`` of each arm that arrived in this step.
    """

    joint_names: tuple[str, ...]
    positions_rad: tuple[float, ...]
    arrived: tuple[tuple[str, tuple[float, float]], ...]


class ArmMotion:
    """Joint goals of both arms from Cartesian targets (Prop. 1), followed step by step.

    Args:
        arm: the arms' geometry (names, links, gears, limits, joint speed).
        gain: Prop. 1 step fraction per iteration, in (0, 1].
        damping_m: damped least-squares lambda, m.
        plane_tolerance_m: largest accepted |y| of a target: each arm moves in its x-z plane.
        arrived_rad: an arm has arrived when every joint is this close to its goal.
    """

    def __init__(self, arm: ArmGeometry, *, gain: float, damping_m: float,
                 plane_tolerance_m: float, arrived_rad: float) -> None:
        _check_options(gain, damping_m)
        self.arm = arm
        self._gain, self._damping_m = gain, damping_m
        self._plane_tolerance_m, self._arrived_rad = plane_tolerance_m, arrived_rad
        #: arm name -> joint angles theta (3,) rad to reach.
        self.goals: dict[str, FloatArray] = {}

    @property
    def moving(self) -> bool:
        """True while an arm has a goal it has not reached."""
        return bool(self.goals)

    def set_target(self, arm_name: str, point_m: tuple[float, float, float],
                   theta_measured: FloatArray | None) -> FloatArray:
        """Accept a target (x, y, z) m in the shoulder frame; returns the joint goal.

        The Prop. 1 iteration starts from the measured joints (zeros if none yet).

        Raises:
            ArmTargetRejectedError: an unknown arm, a non-finite or off-plane point, or one out
                of reach; the previous goal is kept.
        """
        x, y, z = point_m
        if arm_name not in self.arm.names:
            raise ArmTargetRejectedError(
                f"unknown arm frame {arm_name!r}; expected one of {list(self.arm.names)}")
        if not all(math.isfinite(v) for v in (x, y, z)):
            raise ArmTargetRejectedError(f"non-finite target ({x}, {y}, {z})")
        if abs(y) > self._plane_tolerance_m:
            raise ArmTargetRejectedError(f"target y={y:.4f} m is off the arm's x-z plane")
        theta = np.zeros(3) if theta_measured is None else theta_measured
        try:
            phi = solve_arm_target((x, z), motor_from_joint(theta, self.arm.gear_ratios),
                                   self.arm, gain=self._gain, damping_m=self._damping_m)
        except UnreachableTargetError as exc:
            raise ArmTargetRejectedError(str(exc)) from exc
        goal = joint_from_motor(phi, self.arm.gear_ratios)
        self.goals[arm_name] = goal
        return goal

    def step(self, measured: Mapping[str, FloatArray], dt: float) -> ArmCommand:
        """Joint commands for the next ``dt`` s from the measured joints of each arm.

        An arm within ``arrived_rad`` of its goal has arrived: its goal is dropped and
        it gets no command. An arm not yet measured is skipped.
        """
        max_step = self.arm.max_joint_speed_rad_s * check_dt(dt)
        names: list[str] = []
        positions: list[float] = []
        arrived: list[tuple[str, tuple[float, float]]] = []
        for arm_name, goal in list(self.goals.items()):
            theta = measured.get(arm_name)
            if theta is None:
                continue
            if np.max(np.abs(goal - theta)) <= self._arrived_rad:
                hand = forward_kinematics(theta, self.arm.link_lengths_m)
                arrived.append((arm_name, (float(hand[0]), float(hand[1]))))
                del self.goals[arm_name]
                continue
            names += self.arm.joint_names(arm_name)
            positions += [float(v) for v in joint_step_towards(theta, goal, max_step)]
        return ArmCommand(tuple(names), tuple(positions), tuple(arrived))
