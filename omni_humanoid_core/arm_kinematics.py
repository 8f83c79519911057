"""Planar 3-joint arm: gear trains, forward kinematics, Jacobians and reach (eqs 1-5, 7-8).

Pure numpy. Positions are (x forward, y up) in metres in the arm's sagittal plane,
from the shoulder axis; angles in rad. ``theta`` (3,) are the joint angles (shoulder,
elbow, wrist); ``phi`` (3,) the actuating-gear (motor) angles of Def. 1, with
``theta = gear_ratios * phi`` element-wise and ``gear_ratios = (1, n6/n8, n1/n5)``
(``ArmGeometry.gear_ratios``). Joint limits apply to ``theta``. The Prop. 1 law (eq 6)
and the motion towards a target are in :mod:`omni_humanoid_core.arm_motion`.

Errata followed here (docs/equations.md erratum 7): the text calls both
elbow and wrist theta2 (the elbow is theta1); eq (7)'s last sum must run from i = 0;
eq (6)'s matrix is garbled (x row with cos terms, y row with sin, and cumulative sums
over the wrong links). The Jacobian is derived from eqs (1)-(2) instead: column j of
``d(x, y)/d(theta)`` sums link i's ``l_i (-sin q_i, cos q_i)`` over i >= j, with
``q_i = theta_0 + ... + theta_i``; through the gears, ``d(x, y)/d(phi) = J diag(gears)``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from omni_humanoid_core.checks import FloatArray, finite_vector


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
        >>> forward_kinematics([0.0, np.pi / 2, 0.0], [0.25, 0.22, 0.10]).round(6)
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
    # eq. (7), docs/equations.md erratum 7; column j = sum_{i>=j} l_i (-sin q_i, cos q_i)
    return _suffix_sums(lengths * np.array([-np.sin(q), np.cos(q)]))


def motor_jacobian(
    phi: npt.ArrayLike, link_lengths_m: npt.ArrayLike, gear_ratios: npt.ArrayLike
) -> FloatArray:
    """``d(x, y)/d(phi) = J(theta) diag(gear_ratios)`` in m/rad, (2, 3) (eq 6, corrected).

    Raises:
        ValueError: as :func:`jacobian` and :func:`joint_from_motor`.
    """
    gears = finite_vector(gear_ratios, 3, "gear_ratios")
    # eq. (6), corrected: docs/equations.md erratum 7 (from eqs 1-2 and the gears, eqs 3-5)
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
