"""The odometry direction table: the direction dependence of the encoders' translation.

Not in the paper: robot.yaml's ``base.odometry_direction_table_deg`` (and
``odometry_roller_phase_direction_table_deg``), fitted by ``omni_humanoid_sim.calibrate``
and applied by :class:`~omni_humanoid_core.encoder_odometry.EncoderOdometry` to each body
translation (docs/equations.md, "Odometry calibration"). Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from omni_humanoid_core.checks import FloatArray, finite_vector
from omni_humanoid_core.robot_config import BaseGeometry


@dataclass(frozen=True)
class OdometryCorrection:
    """Direction-dependent correction of the encoders' body translation.

    Real mecanum rollers do not realise the linear model equally in every direction: on
    the plant a drive along -x goes 0.3 % further than one along +x, and on a diagonal
    two wheels stand still (docs/plant.md, "Odometry calibration"). The axis gains of
    :class:`BaseKinematics` fit +x, +y and yaw only. This table holds, for body
    directions theta_j, the realised over the gain-corrected translation as a complex
    gain ``c_j = scale_j exp(i rotation_j)``; a translation ``v`` in direction theta
    becomes ``c(theta) v`` (complex product), with ``c`` interpolated linearly and
    periodically between the table's directions. The identity table is ``c = 1``.

    Attributes:
        directions_rad: (n,) strictly increasing directions in [0, 2 pi).
        gains: (n,) complex gains.
    """

    directions_rad: FloatArray
    gains: NDArray[np.complex128]
    _periodic: tuple[FloatArray, FloatArray, FloatArray] = field(
        init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The periodic extension that gain() interpolates in, built once: one turn up.
        theta = np.append(self.directions_rad, self.directions_rad[0] + 2.0 * math.pi)
        gains = np.append(self.gains, self.gains[0])
        object.__setattr__(self, "_periodic", (theta, gains.real.copy(), gains.imag.copy()))

    @classmethod
    def identity(cls) -> OdometryCorrection:
        """The table that changes nothing."""
        return cls(np.zeros(1), np.ones(1, dtype=np.complex128))

    @classmethod
    def from_table(
        cls, directions_rad: ArrayLike, scales: ArrayLike, rotations_rad: ArrayLike
    ) -> OdometryCorrection:
        """Build from measured rows (an empty table is the identity).

        Raises:
            ValueError: for unequal lengths, non-finite values, directions outside
                [0, 2 pi) or not strictly increasing, or a non-positive scale.
        """
        theta, scale, rot = (np.asarray(a, dtype=np.float64).ravel()
                             for a in (directions_rad, scales, rotations_rad))
        if not theta.size == scale.size == rot.size:
            raise ValueError(f"odometry table columns differ in length: {theta.size}, "
                             f"{scale.size}, {rot.size}")
        if theta.size == 0:
            return cls.identity()
        if not all(np.all(np.isfinite(a)) for a in (theta, scale, rot)):
            raise ValueError("odometry table values must be finite")
        if theta[0] < 0.0 or theta[-1] >= 2.0 * math.pi or np.any(np.diff(theta) <= 0.0):
            raise ValueError("odometry table directions must increase strictly within "
                             f"[0, 2 pi), got {theta}")
        if np.any(scale <= 0.0):
            raise ValueError(f"odometry table scales must be positive, got {scale}")
        return cls(theta, scale * np.exp(1j * rot))

    @classmethod
    def from_geometry(cls, geometry: BaseGeometry, *, roller_phase: bool = False
                      ) -> OdometryCorrection:
        """robot.yaml's ``base.odometry_direction_table`` (identity when absent), or with
        ``roller_phase`` its ``odometry_roller_phase_direction_table``, fitted on the
        odometry of :class:`RollerPhaseForward`."""
        table = (geometry.odometry_roller_phase_direction_table if roller_phase
                 else geometry.odometry_direction_table)
        rows = np.asarray(table, dtype=np.float64).reshape(-1, 3)
        return cls.from_table(rows[:, 0], rows[:, 1], rows[:, 2])

    def gain(self, direction_rad: float) -> complex:
        """The interpolated complex gain for travel in ``direction_rad``."""
        theta, real, imag = self._periodic
        # periodic: a direction below the first entry is taken one turn up
        x = (direction_rad - theta[0]) % (2.0 * math.pi) + theta[0]
        return complex(np.interp(x, theta, real), np.interp(x, theta, imag))

    def apply(self, translation_xy: ArrayLike) -> FloatArray:
        """The corrected (2,) body translation (or velocity) of a measured one."""
        v = finite_vector(translation_xy, 2, "translation_xy")
        corrected = self.gain(math.atan2(v[1], v[0])) * complex(v[0], v[1])
        return np.array([corrected.real, corrected.imag])
