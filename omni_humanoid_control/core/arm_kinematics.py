"""Planar 3-joint arm: forward kinematics, Jacobians and the Prop. 1 law (eqs 1-8).

Pure numpy. Positions are (x forward, y up) in metres in the arm's sagittal plane,
from the shoulder axis; angles in rad. ``theta`` (3,) are the joint angles (shoulder,
elbow, wrist); ``phi`` (3,) the actuating-gear (motor) angles of Def. 1, with
``theta = gear_ratios * phi`` element-wise and ``gear_ratios = (1, n6/n8, n1/n5)``
(``ArmGeometry.gear_ratios``). Joint limits apply to ``theta``.

Errata followed here (PAPER_NOTES 7, see ``docs/equations.md``): the text calls both
elbow and wrist theta2 (the elbow is theta1); eq (7)'s last sum must run from i = 0;
eq (6)'s matrix is garbled (x row with cos terms, y row with sin, and cumulative sums
over the wrong links). The Jacobian is derived from eqs (1)-(2) instead: column j of
``d(x, y)/d(theta)`` sums link i's ``l_i (-sin q_i, cos q_i)`` over i >= j, with
``q_i = theta_0 + ... + theta_i``; through the gears, ``d(x, y)/d(phi) = J diag(gears)``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from omni_humanoid_control.core.checks import FloatArray, finite_vector
from omni_humanoid_control.core.robot_config import ArmGeometry


class UnreachableTargetError(ValueError):
    """A Cartesian target the arm cannot reach.

    Attributes:
        distance_m: the target's distance from the shoulder, m.
        min_reach_m: the inner radius of the workspace annulus, m.
        max_reach_m: the outer radius, l1 + l2 + l3, m.
    """

    def __init__(
        self, message: str, *, distance_m: float, min_reach_m: float, max_reach_m: float
    ) -> None:
        super().__init__(message)
        self.distance_m = distance_m
        self.min_reach_m = min_reach_m
        self.max_reach_m = max_reach_m


def _lengths(link_lengths_m: npt.ArrayLike) -> FloatArray:
    lengths = finite_vector(link_lengths_m, 3, "link_lengths_m")
    if np.any(lengths <= 0.0):
        raise ValueError(f"link_lengths_m must be positive, got {lengths.tolist()}")
    return lengths


def _suffix_sums(terms: FloatArray) -> FloatArray:
    """Column j of the result is the sum of columns i >= j of ``terms`` (2, 3)."""
    return np.cumsum(terms[:, ::-1], axis=1)[:, ::-1]


def joint_from_motor(phi: npt.ArrayLike, gear_ratios: npt.ArrayLike) -> FloatArray:
    """Joint angles from actuating-gear angles (Def. 1, eqs 3-5).

    Args:
        phi: (3,) gear angles (phi0, phi6, phi1 in the paper's numbering), rad.
        gear_ratios: (3,) ``(1, n6/n8, n1/n5)``.

    Returns:
        (3,) theta in rad.

    Raises:
        ValueError: for wrong shapes or non-finite inputs.
    """
    # eqs. (3)-(5), Def. 1: theta0 = phi0, theta1 = (n6/n8) phi6, theta2 = (n1/n5) phi1
    theta: FloatArray = finite_vector(gear_ratios, 3, "gear_ratios") * finite_vector(phi, 3, "phi")
    return theta


def motor_from_joint(theta: npt.ArrayLike, gear_ratios: npt.ArrayLike) -> FloatArray:
    """Actuating-gear angles (3,) rad from joint angles (3,) rad; inverse of eqs 3-5.

    Raises:
        ValueError: for wrong shapes, non-finite inputs or a zero gear ratio.
    """
    gears = finite_vector(gear_ratios, 3, "gear_ratios")
    if np.any(gears == 0.0):
        raise ValueError(f"gear_ratios must be non-zero, got {gears.tolist()}")
    phi: FloatArray = finite_vector(theta, 3, "theta") / gears  # eqs. (3)-(5) inverted
    return phi


def forward_kinematics(theta: npt.ArrayLike, link_lengths_m: npt.ArrayLike) -> FloatArray:
    """Hand position from the joint angles (eqs 1-2).

    Example:
        >>> forward_kinematics([0.0, math.pi / 2, 0.0], [0.25, 0.22, 0.10]).round(6)
        array([0.25, 0.32])

    Args:
        theta: (3,) joint angles (shoulder, elbow, wrist), rad.
        link_lengths_m: (3,) l1, l2, l3 in m, positive.

    Returns:
        (2,) (x, y) in m.

    Raises:
        ValueError: for wrong shapes, non-finite inputs or non-positive lengths.
    """
    lengths = _lengths(link_lengths_m)
    q = np.cumsum(finite_vector(theta, 3, "theta"))  # q_i = theta_0 + ... + theta_i
    return np.array([lengths @ np.cos(q), lengths @ np.sin(q)])  # eqs. (1)-(2)


def forward_kinematics_motor(
    phi: npt.ArrayLike, link_lengths_m: npt.ArrayLike, gear_ratios: npt.ArrayLike
) -> FloatArray:
    """Hand position (2,) m from the gear angles (3,) rad: eqs 1-2 through eqs 3-5.

    Raises:
        ValueError: as :func:`forward_kinematics` and :func:`joint_from_motor`.
    """
    return forward_kinematics(joint_from_motor(phi, gear_ratios), link_lengths_m)


def jacobian(theta: npt.ArrayLike, link_lengths_m: npt.ArrayLike) -> FloatArray:
    """``d(x, y)/d(theta)`` (eq 7, corrected: the last sum runs from i = 0).

    Args:
        theta: (3,) joint angles, rad.
        link_lengths_m: (3,) l1, l2, l3 in m.

    Returns:
        (2, 3) J in m/rad, so that ``(x_dot, y_dot) = J @ theta_dot``.

    Raises:
        ValueError: as :func:`forward_kinematics`.
    """
    lengths = _lengths(link_lengths_m)
    q = np.cumsum(finite_vector(theta, 3, "theta"))
    # eq. (7), corrected: PAPER_NOTES 7; column j = sum_{i>=j} l_i (-sin q_i, cos q_i)
    return _suffix_sums(lengths * np.array([-np.sin(q), np.cos(q)]))


def motor_jacobian(
    phi: npt.ArrayLike, link_lengths_m: npt.ArrayLike, gear_ratios: npt.ArrayLike
) -> FloatArray:
    """``d(x, y)/d(phi) = J(theta) diag(gear_ratios)`` in m/rad, (2, 3) (eq 6, corrected).

    Raises:
        ValueError: as :func:`jacobian` and :func:`joint_from_motor`.
    """
    gears = finite_vector(gear_ratios, 3, "gear_ratios")
    # eq. (6), corrected: PAPER_NOTES 7 (derived from eqs 1-2 with the gears of eqs 3-5)
    return jacobian(joint_from_motor(phi, gears), link_lengths_m) * gears


def jacobian_dot(
    theta: npt.ArrayLike, theta_dot: npt.ArrayLike, link_lengths_m: npt.ArrayLike
) -> FloatArray:
    """Time derivative of :func:`jacobian` along a joint motion (eq 8).

    The hand acceleration is ``J @ theta_ddot + J_dot @ theta_dot`` (eq 8).

    Args:
        theta: (3,) joint angles, rad.
        theta_dot: (3,) joint rates, rad/s.
        link_lengths_m: (3,) l1, l2, l3 in m.

    Returns:
        (2, 3) J-dot in m/(rad s).

    Raises:
        ValueError: for wrong shapes, non-finite inputs or non-positive lengths.
    """
    lengths = _lengths(link_lengths_m)
    q = np.cumsum(finite_vector(theta, 3, "theta"))
    q_dot = np.cumsum(finite_vector(theta_dot, 3, "theta_dot"))
    # eq. (8): d/dt of l_i (-sin q_i, cos q_i) is l_i q_dot_i (-cos q_i, -sin q_i)
    return _suffix_sums(lengths * q_dot * np.array([-np.cos(q), -np.sin(q)]))


#: Distance (m) within which a target counts as on the workspace boundary.
REACH_SLACK_M = 1e-9


def reach_radii(link_lengths_m: npt.ArrayLike) -> tuple[float, float]:
    """Inner and outer radius (m) of the workspace annulus, ignoring joint limits.

    The outer radius is l1 + l2 + l3; the inner is ``max(0, 2 max(l) - sum(l))``.

    Raises:
        ValueError: as :func:`forward_kinematics`.
    """
    lengths = _lengths(link_lengths_m)
    total = float(lengths.sum())
    return max(0.0, 2.0 * float(lengths.max()) - total), total


def check_reachable(target: npt.ArrayLike, link_lengths_m: npt.ArrayLike) -> None:
    """Raise if ``target`` (2,) m lies outside the workspace annulus (:func:`reach_radii`).

    Raises:
        UnreachableTargetError: naming the target's distance and the reach.
        ValueError: for a wrong shape or non-finite target.
    """
    inner, outer = reach_radii(link_lengths_m)
    distance = float(np.hypot(*finite_vector(target, 2, "target")))
    # The slack absorbs rounding: a fully stretched arm's own FK may land 1e-16 m outside.
    if not inner - REACH_SLACK_M <= distance <= outer + REACH_SLACK_M:
        raise UnreachableTargetError(
            f"target at {distance:.4f} m from the shoulder is outside the reach "
            f"[{inner:.4f}, {outer:.4f}] m",
            distance_m=distance,
            min_reach_m=inner,
            max_reach_m=outer,
        )


def closest_reachable_point(target: npt.ArrayLike, link_lengths_m: npt.ArrayLike) -> FloatArray:
    """The point of the workspace annulus nearest to ``target`` (2,) m.

    A target inside the annulus is returned unchanged; one outside is moved radially
    onto its boundary (a target at the shoulder itself onto the +x axis). Joint limits
    are ignored, so :func:`solve_arm_target` may still fail near the inner boundary.

    Raises:
        ValueError: for a wrong shape or non-finite target.
    """
    inner, outer = reach_radii(link_lengths_m)
    point = finite_vector(target, 2, "target")
    distance = float(np.hypot(*point))
    direction = point / distance if distance > 0.0 else np.array([1.0, 0.0])
    return direction * min(max(distance, inner), outer)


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

    The gear increment is ``gain * J_phi^+ e`` with the damped least-squares inverse.
    A joint at a limit that the increment would push further is frozen (its Jacobian
    column removed) and the increment recomputed, so the free joints do its share.
    The joint increment is then scaled uniformly so that no joint moves more than
    ``max_step_rad``.
    """
    gears = np.asarray(arm.gear_ratios, dtype=np.float64)
    low, high = _limits(arm)
    error = target - forward_kinematics(theta, arm.link_lengths_m)
    j = motor_jacobian(motor_from_joint(theta, gears), arm.link_lengths_m, gears)
    free = np.ones(3, dtype=bool)
    for _ in range(3):
        j_free = j * free
        # eq. (6), Prop. 1, with the damped least-squares inverse J^T (J J^T + lambda^2 I)^-1
        phi_step = gain * j_free.T @ np.linalg.solve(
            j_free @ j_free.T + damping_m**2 * np.eye(2), error
        )
        step = gears * phi_step  # eqs. (3)-(5): gear increments to joint increments
        blocked = ((theta <= low) & (step < 0.0)) | ((theta >= high) & (step > 0.0))
        if not np.any(blocked & free):
            break
        free &= ~blocked
    largest = float(np.max(np.abs(step)))
    if largest > max_step_rad:
        step *= max_step_rad / largest
    return step, float(np.hypot(*error))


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


def arm_step(
    theta_measured: npt.ArrayLike,
    target: npt.ArrayLike,
    dt: float,
    arm: ArmGeometry,
    *,
    gain: float = 0.5,
    damping_m: float = 0.01,
) -> FloatArray:
    """Next joint position command: one rate-limited Prop. 1 step (for the arm node).

    It takes one iteration of :func:`solve_arm_target` from the measured joints, with
    the joint increment capped at ``arm.max_joint_speed_rad_s * dt``, and clips the
    result to the joint limits. It is local and does not check reachability: an
    unreachable target draws the hand towards the nearest reachable point, and a joint
    limit may stall it. Check new targets with :func:`solve_arm_target`.

    Args:
        theta_measured: (3,) measured joint angles, rad.
        target: (2,) hand target (x forward, y up) in m from the shoulder.
        dt: time until the next command, s, positive.
        arm: link lengths, gear ratios, joint limits and joint speed limit.
        gain: step fraction in (0, 1].
        damping_m: damped least-squares lambda in m, positive.

    Returns:
        (3,) joint position command theta in rad.

    Raises:
        ValueError: for bad shapes, non-finite inputs, ``dt <= 0`` or bad options.
    """
    _check_options(gain, damping_m)
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be positive and finite, got {dt}")
    low, high = _limits(arm)
    theta = np.clip(finite_vector(theta_measured, 3, "theta_measured"), low, high)
    goal = finite_vector(target, 2, "target")
    step, _ = _prop1_increment(
        theta, goal, arm, gain, damping_m, arm.max_joint_speed_rad_s * dt
    )
    return np.clip(theta + step, low, high)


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
