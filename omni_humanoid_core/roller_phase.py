"""The roller-phase forward map: body motion from the roller each wheel stands on.

Not in the paper: eq (24)'s translation with the tilt of each wheel's roller, which the
constant map of :class:`~omni_humanoid_core.kinematics.BaseKinematics` averages over a
pitch (docs/equations.md, "the long tracks"; measured by ``bench odometry``, used by the
observer with ``fusion_observer``'s ``odometry_roller_phase``). Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, finite_array
from omni_humanoid_core.robot_config import BaseGeometry


def roller_tilt_rad(wheel_angles_rad: ArrayLike, rollers_per_wheel: int) -> FloatArray:
    """The angle from the bottom (rad, in [-pi/N, pi/N)) of the roller each wheel stands on.

    Roller j sits ``2 pi j / N`` about the axle from the bottom at wheel angle 0
    (``robot_model.roller_frames``), so the one nearest the bottom is ``phi`` wrapped to
    the nearest multiple of the pitch ``2 pi / N``. Its sign does not matter below (only
    its cosine does), so neither does the axle's direction.

    Example:
        >>> roller_tilt_rad([0.0, 0.1, 0.35, -0.35], 10).round(4).tolist()
        [0.0, 0.1, -0.2783, 0.2783]
    """
    if rollers_per_wheel < 1:
        raise ValueError(f"rollers_per_wheel must be >= 1, got {rollers_per_wheel}")
    pitch = 2.0 * math.pi / rollers_per_wheel
    phi = np.asarray(wheel_angles_rad, dtype=np.float64)
    return np.mod(phi + 0.5 * pitch, pitch) - 0.5 * pitch


class RollerPhaseForward:
    """Body motion from wheel motion, with the tilt of the roller each wheel stands on.

    A roller at angle theta from the bottom has its axis tilted out of the floor plane,
    so the contact's constraint direction is ``(sin45 cos theta, cos45)`` in wheel axes
    (docs/plant.md, "Why this geometry gives the PHYSICAL kinematics", effect 1). For
    the 45-degree layout the hub velocity ``v_k`` of wheel k then obeys
    ``r sin(gamma) phi_dot_k = beta_x v_kx + beta_y v_ky / cos(theta_k)``, the PHYSICAL
    model's row with its axle (y) part divided by ``cos theta_k``. A fast wheel sweeps
    theta over a pitch and the :class:`BaseKinematics` gains hold the average; a slow one
    (the two "standing" wheels of a diagonal) keeps one theta over metres, which the
    constant map cannot follow.

    The increments are solved by least squares of the four rows at each wheel's tilt
    (:meth:`matrix`, the pseudo-inverse of the rows, like ``BaseKinematics``' forward
    matrix).
    ``body_axis_gains`` scale the result as in the constant map, divided by this map's
    own mean gain over a pitch for the same motion, so that for +x, +y and a turn (the
    wheels turning together) it agrees with the constant map on average.
    """

    #: Samples of a pitch over which the mean gain is taken.
    MEAN_SAMPLES = 256

    def __init__(self, geometry: BaseGeometry) -> None:
        if not math.isclose(geometry.roller_angle_rad, math.pi / 4.0):
            raise ValueError("RollerPhaseForward needs 45-degree rollers, got "
                             f"{math.degrees(geometry.roller_angle_rad):g} deg")
        alpha = np.asarray(geometry.wheel_angles_rad, dtype=np.float64)
        beta = alpha - 0.5 * math.pi
        length = geometry.wheel_center_distance_m
        self._rollers = geometry.rollers_per_wheel
        self._bx, self._by = np.cos(beta), np.sin(beta)
        # the yaw column: hub velocity of a turn, -wz y_k along x and +wz x_k along y
        self._turn_x = -self._bx * length * np.sin(alpha)
        self._turn_y = self._by * length * np.cos(alpha)
        self._scale = geometry.wheel_radius_m * math.sin(geometry.roller_angle_rad)
        tilts = (np.arange(self.MEAN_SAMPLES) + 0.5) / self.MEAN_SAMPLES - 0.5
        tilts *= 2.0 * math.pi / self._rollers
        level = self._rows(np.zeros(4))
        # each axis' own motion read back through the rows of every tilt, averaged
        mean = np.mean([np.diag(np.linalg.pinv(self._rows(np.full(4, t))) @ level)
                        for t in tilts], axis=0)
        self._gains: FloatArray = np.asarray(
            np.asarray(geometry.body_axis_gains, dtype=np.float64) / mean, dtype=np.float64)

    @property
    def gains(self) -> FloatArray:
        """(3,) the factors applied to the solved (vx, vy, wz) increments."""
        return self._gains.copy()

    def _rows(self, tilt_rad: FloatArray) -> FloatArray:
        inv_cos = 1.0 / np.cos(tilt_rad)
        return np.column_stack((self._bx, self._by * inv_cos,
                                self._turn_x + self._turn_y * inv_cos)) / self._scale

    def matrix(self, wheel_angles_rad: ArrayLike) -> FloatArray:
        """The (3, 4) forward matrix at ``wheel_angles_rad`` (4,): body motion
        ``(dx, dy, dyaw) = matrix @ dphi`` (or the twist of wheel rates)."""
        tilt = roller_tilt_rad(finite_array(wheel_angles_rad, "wheel_angles_rad", (4,)),
                               self._rollers)
        return np.asarray(self._gains[:, None] * np.linalg.pinv(self._rows(tilt)),
                          dtype=np.float64)

    def forward(self, wheel_angles_rad: ArrayLike, increments_rad: ArrayLike) -> FloatArray:
        """The (3,) body increment (dx, dy, dyaw) of wheel-angle ``increments_rad`` (4,)
        made about ``wheel_angles_rad`` (4,) (the midpoint of the step)."""
        increments = finite_array(increments_rad, "increments_rad", (4,))
        return np.asarray(self.matrix(wheel_angles_rad) @ increments, dtype=np.float64)
