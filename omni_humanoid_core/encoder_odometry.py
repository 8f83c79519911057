"""Encoder odometry of the base: wheel angles, rates, body twist, yaw and position (eqs 18-25).

Pure numpy; every function takes its timestamps explicitly and never reads a clock.
The base model is not hard-coded: the functions take the (3, 4) forward matrix ``F``
with ``(vx, vy, wz) = F @ phi_dot`` (body twist from wheel rates), for example
``BaseKinematics.forward_matrix`` from :mod:`omni_humanoid_core.kinematics`.

Errata followed here (see ``docs/equations.md``):

- PAPER_NOTES 3: wheel rates use the corrected three-point derivative of
  :mod:`omni_humanoid_core.numerics` instead of eq (19)'s s^2 denominator.
- PAPER_NOTES 5: eqs (21)-(22) swap sin and cos against K (eq 14) and lack the
  least-squares factor; the velocity observer is ``F @ phi_dot`` (least squares of the
  physical model: ``(vx, vy) = (r_eff / 2) K phi_dot`` for the 45-degree layout).
- PAPER_NOTES 4: eq (23) lacks 1/R. Encoder yaw is the third row of ``F`` applied to
  the wheel angles, ``-(r_eff / 4L) sum(phi_k)`` for the physical model, plus an offset
  so that it starts at the initial yaw; its rate (eq 24) is the same row on the rates.

Beyond the paper: :class:`OdometryCorrection`, the calibrated direction dependence of
the rollers' translation (docs/plant.md, "Odometry calibration"), and
:class:`RollerPhaseForward`, a forward map that knows which roller each wheel stands on
(docs/equations.md, "the long tracks"; measured by ``bench odometry``, used by the
observer with ``fusion_observer``'s ``odometry_roller_phase``, on by default, and its own
direction table).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike, NDArray

from omni_humanoid_core.checks import FloatArray, finite_array, finite_vector
from omni_humanoid_core.kinematics import rotation
from omni_humanoid_core.numerics import (
    BackwardDerivative,
    TrapezoidIntegrator,
    lagrange_backward_derivative,
    three_point_backward_derivative,
)
from omni_humanoid_core.robot_config import BaseGeometry


def pulses_to_angle(pulses: npt.ArrayLike, pulses_per_rev: float) -> FloatArray:
    """Wheel angle from an encoder pulse count (eq 18).

    Example:
        >>> float(pulses_to_angle(512, 1024))  # half a revolution
        3.141592653589793

    Args:
        pulses: eta, the signed pulse count (scalar or array, e.g. (4,)).
        pulses_per_rev: R, encoder pulses per wheel revolution, positive.

    Returns:
        phi in rad, the shape of ``pulses``.

    Raises:
        ValueError: if ``pulses_per_rev`` is not positive and finite, or ``pulses`` is not
            finite.
    """
    if not math.isfinite(pulses_per_rev) or pulses_per_rev <= 0.0:
        raise ValueError(f"pulses_per_rev must be positive and finite, got {pulses_per_rev}")
    eta = finite_array(pulses, "pulses")
    angle: FloatArray = 2.0 * math.pi * eta / pulses_per_rev  # eq. (18)
    return angle


def wheel_rates_from_pulses(
    times: npt.ArrayLike, pulses: npt.ArrayLike, pulses_per_rev: float
) -> FloatArray:
    """Wheel angular rates from the last three pulse counts (eqs 19-20, corrected).

    Eq (20)'s tangential speed is left to the forward matrix, which holds the radius.

    Args:
        times: (3,) sample times in s, oldest first, strictly increasing.
        pulses: (3, ...) pulse counts; row i at ``times[i]`` (e.g. (3, 4) for 4 wheels).
        pulses_per_rev: R, pulses per revolution.

    Returns:
        phi_dot in rad/s at ``times[2]``, shape ``pulses.shape[1:]``.

    Raises:
        ValueError: as :func:`pulses_to_angle` and
            :func:`~omni_humanoid_core.numerics.three_point_backward_derivative`.
    """
    angles = pulses_to_angle(pulses, pulses_per_rev)  # eq. (18)
    return three_point_backward_derivative(times, angles)  # eqs. (19)-(20), PAPER_NOTES 3


def _forward(forward_matrix: npt.ArrayLike) -> FloatArray:
    return finite_array(forward_matrix, "forward_matrix", (3, 4))


def encoder_body_twist(forward_matrix: npt.ArrayLike, wheel_rates: npt.ArrayLike) -> FloatArray:
    """Body twist from the four wheel rates (Prop. 3, eqs 21-22 corrected; eq 24).

    Args:
        forward_matrix: (3, 4) F with ``(vx, vy, wz) = F @ phi_dot``.
        wheel_rates: (4,) phi_dot in rad/s.

    Returns:
        (3,) body twist (vx m/s, vy m/s, wz rad/s) in ``base_link``.

    Raises:
        ValueError: for wrong shapes or non-finite inputs.
    """
    # eqs. (21)-(22), corrected: PAPER_NOTES 5 (least squares of the base model)
    twist: FloatArray = _forward(forward_matrix) @ finite_array(wheel_rates, "wheel_rates", (4,))
    return twist


def encoder_yaw(
    forward_matrix: npt.ArrayLike, wheel_angles: npt.ArrayLike, offset_rad: float = 0.0
) -> float:
    """Encoder yaw from the wheel angles (eq 23, corrected).

    The yaw rate is ``F[2] @ phi_dot`` and F is constant, so the yaw is
    ``offset + F[2] @ phi``; for the physical model ``F[2] = -(r_eff / 4L) (1, 1, 1, 1)``.

    Args:
        forward_matrix: (3, 4) F.
        wheel_angles: (4,) phi in rad.
        offset_rad: yaw at ``phi = 0``; choose ``yaw0 - F[2] @ phi0`` to start at yaw0.

    Returns:
        Yaw in rad, not wrapped (continuous while the wheels turn).

    Raises:
        ValueError: for wrong shapes or non-finite inputs.
    """
    row = _forward(forward_matrix)[2]
    phi = finite_array(wheel_angles, "wheel_angles", (4,))
    return float(offset_rad + row @ phi)  # eq. (23), corrected: PAPER_NOTES 4


def encoder_yaw_rate(forward_matrix: npt.ArrayLike, wheel_rates: npt.ArrayLike) -> float:
    """Encoder yaw rate ``F[2] @ phi_dot`` in rad/s (eq 24, corrected as eq 23).

    Raises:
        ValueError: for wrong shapes or non-finite inputs.
    """
    row = _forward(forward_matrix)[2]
    return float(row @ finite_array(wheel_rates, "wheel_rates", (4,)))  # eq. (24), PAPER_NOTES 4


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


class EncoderOdometry:
    """The encoder half of the observer: yaw (eq 23), twist (Prop. 3, eq 24), position (eq 25).

    Each sample updates the encoder yaw and, from the second sample on, the body twist by
    the corrected backward derivative (eq 19). The position is the trapezoid integral
    (eq 25) of the consecutive-sample body velocity rotated into ``odom`` by the heading
    the caller supplies (the fused yaw); the first interval uses the two-point velocity,
    which gives that interval's encoder displacement exactly.

    Args:
        forward_matrix: (3, 4) F with body twist ``(vx, vy, wz) = F @ phi_dot``.
        start_xy: (2,) the initial position in ``odom``, m.
        rate_stride: the three points of eq (19) for the published velocity are this many
            samples apart (1: consecutive samples). At 250 Hz one 2048-pulse count is
            0.77 rad/s of rate; a stride of 5 spreads it over 20 ms, for five times less
            quantisation noise and about 20 ms more lag.
        correction: the calibrated direction dependence of the translation, applied to
            the body velocity before it is published and integrated; None = identity.
        roller_phase: if given, the body translation comes from this map at the sample's
            wheel angles instead of ``forward_matrix`` (the yaw still from
            ``forward_matrix``), and ``correction`` applies after it.

    Raises:
        ValueError: for a bad forward matrix, start or stride.
    """

    def __init__(self, forward_matrix: npt.ArrayLike, start_xy: npt.ArrayLike, *,
                 rate_stride: int = 1, correction: OdometryCorrection | None = None,
                 roller_phase: RollerPhaseForward | None = None) -> None:
        if rate_stride < 1:
            raise ValueError(f"encoder_rate_stride must be >= 1, got {rate_stride}")
        self._forward = _forward(forward_matrix)
        self._correction = correction or OdometryCorrection.identity()
        self._roller_phase = roller_phase
        self._stride = int(rate_stride)
        self._history: deque[tuple[float, FloatArray]] = deque(maxlen=2 * self._stride + 1)
        self._wheel_rates = BackwardDerivative()
        self._position = TrapezoidIntegrator(finite_array(start_xy, "initial_pose x, y", (2,)))
        self._offset: float | None = None
        self._previous_t: float | None = None
        #: Encoder yaw (eq 23), rad, unwrapped; None before the first sample.
        self.yaw_rad: float | None = None
        #: Encoder yaw rate (eq 24), rad/s; None before the second sample.
        self.rate_rad_s: float | None = None
        #: Body velocity (vx, vy) in ``base_link`` from the strided rate, m/s.
        self.body_velocity = np.zeros(2)

    @property
    def position(self) -> FloatArray:
        """(2,) integrated position in ``odom`` at the newest sample, m."""
        return self._position.value

    def at_rest(self, speed_m_s: float, rate_rad_s: float) -> bool:
        """True when two or more samples show a body speed and yaw rate below the bounds."""
        return (
            self.rate_rad_s is not None
            and abs(self.rate_rad_s) < rate_rad_s
            and float(np.hypot(*self.body_velocity)) < speed_m_s
        )

    def update(self, t: float, wheel_angles: FloatArray, initial_yaw_rad: float,
               heading_rad: Callable[[], float]) -> None:
        """Add a checked (4,) wheel-angle sample at ``t`` (later than the previous one).

        ``initial_yaw_rad`` fixes the encoder yaw's offset at the first sample;
        ``heading_rad`` is called after the yaw update for the yaw that rotates this
        sample's velocity into ``odom``.
        """
        phi = wheel_angles
        previous_t, self._previous_t = self._previous_t, t
        if self._offset is None:
            self._offset = initial_yaw_rad - float(self._forward[2] @ phi)
        self.yaw_rad = encoder_yaw(self._forward, phi, self._offset)  # eq. (23)
        phi_dot = self._wheel_rates.update(t, phi)  # eq. (19), corrected: PAPER_NOTES 3
        if phi_dot is None:
            return
        self._history.append((t, phi))
        smooth = phi_dot
        if self._stride > 1 and len(self._history) == self._history.maxlen:
            (t0, p0), (t1, p1), (t2, p2) = (self._history[i] for i in (0, self._stride, -1))
            # eq. (19), corrected, on samples `stride` apart: the published velocity
            smooth = lagrange_backward_derivative(t0, t1, t2, p0, p1, p2)
        first_velocity = self.rate_rad_s is None
        fine = encoder_body_twist(self._forward, phi_dot)  # Prop. 3, eqs. (21)-(22), (24)
        twist = encoder_body_twist(self._forward, smooth)
        if self._roller_phase is not None:  # the tilt of each wheel's roller (not in the paper)
            at_phi = self._roller_phase.matrix(phi)
            fine[:2] = encoder_body_twist(at_phi, phi_dot)[:2]
            twist[:2] = encoder_body_twist(at_phi, smooth)[:2]
        # the calibrated direction dependence of the rollers (not in the paper)
        fine[:2] = self._correction.apply(fine[:2])
        twist[:2] = self._correction.apply(twist[:2])
        self.body_velocity = twist[:2]
        self.rate_rad_s = float(twist[2])
        # The position integrates the consecutive-sample rate, which follows the angles
        # closely; the strided rate is what the loops see as velocity.
        v_world = rotation(heading_rad()) @ fine[:2]
        if first_velocity and previous_t is not None:
            self._position.update(previous_t, v_world)  # the two-point rate holds since then
        self._position.update(t, v_world)  # eq. (25), PAPER_NOTES 6
