"""Mecanum base kinematics: the paper's K (Def. 2), K+ (eq 10) and the physical 4x3 map.

Conventions (REP-103): body frame ``base_link`` with +x forward, +y left, yaw
counter-clockwise positive; world frame ``odom``. A body twist is ``(vx, vy, wz)`` in
m/s, m/s, rad/s; wheel rates ``phi_dot`` are (4,) rad/s in the paper's order k = 1..4.

Two models are offered (docs/equations.md errata 1-2):

* ``PAPER``: eqs (9)-(10) as printed, ``u_dot = r K phi_dot`` and
  ``phi_dot = (1/r) K+ u_dot`` on (x, y) only. The yaw column is the rigid-body term
  ``-L wz / r`` so that the map is 4x3 like the physical one.
* ``PHYSICAL`` (default): derived from the wheel geometry. Wheel k's drive direction is
  beta_k = alpha_k - pi/2 (Def. 2), its contact point moves at ``v + wz L t_k`` with the
  tangent ``t_k = -beta_k``, and 45-degree rollers transmit only the velocity component
  along the roller axis, which is beta_k; the rim speed along beta_k is ``r sin(gamma)
  phi_dot`` (gamma: roller angle). Hence::

      phi_dot_k = (cos(beta_k) vx + sin(beta_k) vy - L wz) / r_eff,   r_eff = r sin(gamma)

  Its least-squares inverse is ``(vx, vy) = (r_eff / 2) K phi_dot`` (K K^T = 2 I for the
  45/135/225/315-degree layout) and ``wz = -(r_eff / 4L) sum(phi_dot)``. The paper's
  ``r K`` is therefore too large by ``2 / sin(gamma)`` (2*sqrt(2) for 45-degree rollers).

The same linear maps serve positions (wheel-angle increments, eq 30), velocities (eq 9-10,
15) and accelerations (eqs 16-17): K is stationary, so every order uses one matrix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, finite_vector
from omni_humanoid_core.robot_config import BaseGeometry

#: Smallest singular value of K K^T accepted before the geometry is called singular.
SINGULAR_TOL = 1e-9


class KinematicsMode(Enum):
    """Which base model the core uses."""

    PAPER = "paper"
    PHYSICAL = "physical"


@overload
def wrap_angle(angle_rad: float) -> float: ...


@overload
def wrap_angle(angle_rad: FloatArray) -> FloatArray: ...


def wrap_angle(angle_rad: float | FloatArray) -> float | FloatArray:
    """Wrap an angle (or array of angles) in rad to (-pi, pi]; the package's one version.

    Example:
        >>> wrap_angle(-math.pi)
        3.141592653589793
    """
    if isinstance(angle_rad, float | int):  # the same numbers: Python's % is numpy's mod
        scalar = math.pi - (math.pi - float(angle_rad)) % (2.0 * math.pi)
        return math.pi if scalar <= -math.pi else scalar
    wrapped = math.pi - np.mod(math.pi - np.asarray(angle_rad, dtype=np.float64), 2.0 * math.pi)
    wrapped = np.where(wrapped <= -math.pi, math.pi, wrapped)  # rounding at the boundary
    if isinstance(angle_rad, np.ndarray):
        return np.asarray(wrapped, dtype=np.float64)
    return float(wrapped)


def drive_directions(wheel_angles_rad: ArrayLike) -> FloatArray:
    """beta_k = alpha_k - pi/2, the drive direction of each wheel (Def. 2, Fig. 4).

    Args:
        wheel_angles_rad: (4,) wheel-centre angles alpha_k about the base centre, rad.

    Returns:
        (4,) beta_k in rad.

    Example:
        >>> float(drive_directions([math.pi / 4])[0]) == -math.pi / 4
        True
    """
    return np.asarray(wheel_angles_rad, dtype=np.float64) - math.pi / 2.0


def k_matrix(wheel_angles_rad: ArrayLike) -> FloatArray:
    """The paper's 2x4 kinematic matrix K (Def. 2, eq 14): column k = (cos b_k, sin b_k).

    Example:
        For alpha = 45, 135, 225, 315 deg, ``K @ K.T == 2 I`` (docs/equations.md erratum 1):

        >>> k = k_matrix(np.radians([45.0, 135.0, 225.0, 315.0]))
        >>> np.round(k @ k.T, 12).tolist()
        [[2.0, 0.0], [0.0, 2.0]]
    """
    beta = drive_directions(wheel_angles_rad)
    # eq. (14), Def. 2: K = [cos(alpha_k - pi/2); sin(alpha_k - pi/2)]
    return np.vstack((np.cos(beta), np.sin(beta)))


def k_pseudo_inverse(k: ArrayLike) -> FloatArray:
    """K+ = K^T (K K^T)^-1 (eq 10), the right pseudo-inverse of a 2xN matrix.

    Raises:
        ValueError: if K K^T is singular (wheel drive directions do not span the plane).
    """
    k_arr = np.asarray(k, dtype=np.float64)
    gram = k_arr @ k_arr.T
    smallest = float(np.linalg.svd(gram, compute_uv=False)[-1])
    if smallest < SINGULAR_TOL:
        raise ValueError(
            "K K^T is singular (smallest singular value "
            f"{smallest:.3g}): the wheel drive directions do not span the plane, "
            "so the base is not holonomic with this geometry"
        )
    # eq. (10), Prop. 2: K+ = K^T (K K^T)^-1
    return k_arr.T @ np.linalg.inv(gram)


def rotation(yaw_rad: float) -> FloatArray:
    """2x2 rotation R(yaw) taking body-frame (x, y) vectors to the world frame."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


def yaw_from_quaternion(x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike) -> FloatArray:
    """Yaw (rad, about +z) of quaternions (x, y, z, w), elementwise; the package's one version.

    Example:
        >>> round(float(yaw_from_quaternion(0.0, 0.0, math.sin(0.3), math.cos(0.3))), 6)
        0.6
    """
    qx, qy, qz, qw = (np.asarray(v, dtype=np.float64) for v in (x, y, z, w))
    yaw: FloatArray = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return yaw


def rotate_planar(x: ArrayLike, y: ArrayLike, yaw_rad: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Rotate planar vectors (x, y) by ``yaw_rad`` (body to world), elementwise arrays.

    Example:
        >>> [float(v) for v in rotate_planar(1.0, 0.0, math.pi / 2)]
        [6.123233995736766e-17, 1.0]
    """
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    vx, vy = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    return c * vx - s * vy, s * vx + c * vy


def rotate_body_to_world(vec_xy: ArrayLike, yaw_rad: float) -> FloatArray:
    """World-frame (x, y) of a body-frame (x, y) vector (or of a 3-vector's first two)."""
    v = np.asarray(vec_xy, dtype=np.float64)
    out = v.copy()
    out[:2] = rotation(yaw_rad) @ v[:2]
    return out


def rotate_world_to_body(vec_xy: ArrayLike, yaw_rad: float) -> FloatArray:
    """Body-frame (x, y) of a world-frame vector; a third (yaw) component is kept as is."""
    v = np.asarray(vec_xy, dtype=np.float64)
    out = v.copy()
    out[:2] = rotation(yaw_rad).T @ v[:2]
    return out


@dataclass(frozen=True)
class BaseKinematics:
    """Linear wheel-space <-> body-space maps of the mecanum base.

    Attributes:
        mode: PAPER or PHYSICAL (module docstring).
        k: (2, 4) the paper's K.
        inverse_matrix: (4, 3) J with ``phi_dot = J @ (vx, vy, wz)``.
        forward_matrix: (3, 4) with ``(vx, vy, wz) = F @ phi_dot``; ``F @ J = I``.
    """

    mode: KinematicsMode
    wheel_radius_m: float
    effective_radius_m: float
    wheel_center_distance_m: float
    k: FloatArray
    inverse_matrix: FloatArray
    forward_matrix: FloatArray

    @classmethod
    def from_geometry(
        cls, geometry: BaseGeometry, mode: KinematicsMode = KinematicsMode.PHYSICAL
    ) -> BaseKinematics:
        """Build the maps from robot.yaml's base geometry."""
        return cls.from_parameters(
            wheel_angles_rad=geometry.wheel_angles_rad,
            wheel_radius_m=geometry.wheel_radius_m,
            wheel_center_distance_m=geometry.wheel_center_distance_m,
            roller_angle_rad=geometry.roller_angle_rad,
            mode=mode,
            body_gains=geometry.body_axis_gains if mode is KinematicsMode.PHYSICAL else None,
        )

    @classmethod
    def from_parameters(
        cls,
        *,
        wheel_angles_rad: ArrayLike,
        wheel_radius_m: float,
        wheel_center_distance_m: float,
        roller_angle_rad: float,
        mode: KinematicsMode = KinematicsMode.PHYSICAL,
        body_gains: ArrayLike | None = None,
    ) -> BaseKinematics:
        """Build the maps from explicit geometry.

        ``body_gains`` (x, y, yaw), default 1: the measured ratio of realised to
        geometric body motion (odometry calibration, robot.yaml ``body_axis_gains``).
        The forward map becomes ``diag(g) F`` and the inverse ``J diag(1/g)``, so the
        controller commands what the plant really does and the observer reads it back.

        Raises:
            ValueError: for non-positive lengths, a roller angle outside (0, pi/2], or a
                layout whose K K^T is singular.
        """
        angles = np.asarray(wheel_angles_rad, dtype=np.float64)
        if angles.shape != (4,) or not np.all(np.isfinite(angles)):
            raise ValueError(f"wheel_angles_rad must be 4 finite angles, got {angles}")
        for name, value in (
            ("wheel_radius_m", wheel_radius_m),
            ("wheel_center_distance_m", wheel_center_distance_m),
        ):
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be positive and finite, got {value}")
        if not 0.0 < roller_angle_rad <= math.pi / 2.0:
            raise ValueError(f"roller_angle_rad must be in (0, pi/2], got {roller_angle_rad}")
        k = k_matrix(angles)
        k_plus = k_pseudo_inverse(k)  # raises for a singular layout
        length = wheel_center_distance_m
        yaw_column = np.full((4, 1), -length)  # erratum 2: V_k = beta_k . v - L wz
        if mode is KinematicsMode.PAPER:
            radius = wheel_radius_m
            # eq. (10), Prop. 2: phi_dot = (1/r) K+ u_dot, extended with the yaw column
            inverse = np.hstack((k_plus, yaw_column)) / radius
        else:
            radius = wheel_radius_m * math.sin(roller_angle_rad)
            # Physical model (errata 1-2): phi_dot_k = (beta_k . v - L wz) / r_eff
            inverse = np.hstack((k.T, yaw_column)) / radius
        gains = np.ones(3) if body_gains is None else np.asarray(body_gains, dtype=np.float64)
        if gains.shape != (3,) or not np.all(np.isfinite(gains)) or np.any(gains <= 0.0):
            raise ValueError(f"body_gains must be three positive numbers, got {gains}")
        inverse = inverse / gains  # J diag(1/g): columns scaled
        forward = np.asarray(np.linalg.pinv(inverse), dtype=np.float64)
        return cls(
            mode=mode,
            wheel_radius_m=wheel_radius_m,
            effective_radius_m=radius,
            wheel_center_distance_m=length,
            k=k,
            inverse_matrix=inverse,
            forward_matrix=forward,
        )

    def inverse(self, twist_body: ArrayLike) -> FloatArray:
        """Wheel rates (4,) rad/s from a body twist (3,) (vx m/s, vy m/s, wz rad/s).

        eq. (10) / (31): the same map takes body displacements (m, m, rad) to wheel-angle
        increments (rad) and body accelerations to wheel accelerations (eqs 16-17).
        """
        return self.inverse_matrix @ finite_vector(twist_body, 3, "twist_body")

    def forward(self, phi_dot: ArrayLike) -> FloatArray:
        """Body twist (3,) from wheel rates (4,) rad/s: eq. (9)/(15), least squares."""
        return self.forward_matrix @ finite_vector(phi_dot, 4, "phi_dot")
