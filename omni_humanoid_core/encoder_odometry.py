"""Encoder odometry of the base: wheel angles, rates, body twist, yaw and position (eqs 18-25).

Pure numpy; every function takes its timestamps explicitly and never reads a clock.
The base model is not hard-coded: the functions take the (3, 4) forward matrix ``F``
with ``(vx, vy, wz) = F @ phi_dot`` (body twist from wheel rates), for example
``BaseKinematics.forward_matrix`` from :mod:`omni_humanoid_core.kinematics`.

Errata followed here (docs/equations.md, the errata of "Observers" and "Numerics"):

- Eq (19) ("Numerics"): wheel rates use the corrected three-point derivative of
  :mod:`omni_humanoid_core.numerics` instead of eq (19)'s s^2 denominator.
- Eqs (21)-(22) ("Observers") swap sin and cos against K (eq 14) and lack the
  least-squares factor; the velocity observer is ``F @ phi_dot`` (least squares of the
  physical model: ``(vx, vy) = (r_eff / 2) K phi_dot`` for the 45-degree layout).
- Eq (23) ("Observers") lacks 1/R. Encoder yaw is the third row of ``F`` applied to
  the wheel angles, ``-(r_eff / 4L) sum(phi_k)`` for the physical model, plus an offset
  so that it starts at the initial yaw; its rate (eq 24) is the same row on the rates.

Beyond the paper, :class:`EncoderOdometry` takes two models of its own:
:class:`~omni_humanoid_core.odometry_correction.OdometryCorrection`, the calibrated
direction dependence of the rollers' translation (docs/plant.md, "Odometry
calibration"), and :class:`~omni_humanoid_core.roller_phase.RollerPhaseForward`, a
forward map that knows which roller each wheel stands on (docs/equations.md, "the long
tracks"; measured by ``bench odometry``, used by the observer with ``fusion_observer``'s
``odometry_roller_phase``, on by default, and its own direction table).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from omni_humanoid_core.checks import FloatArray, finite_array
from omni_humanoid_core.kinematics import rotation
from omni_humanoid_core.numerics import (
    BackwardDerivative,
    TrapezoidIntegrator,
    lagrange_backward_derivative,
    three_point_backward_derivative,
)
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.roller_phase import RollerPhaseForward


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
    # eqs. (19)-(20), corrected: docs/equations.md "Numerics"
    return three_point_backward_derivative(times, angles)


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
    # eqs. (21)-(22), corrected: docs/equations.md "Observers" (least squares)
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
    return float(offset_rad + row @ phi)  # eq. (23), corrected: docs/equations.md "Observers"


def encoder_yaw_rate(forward_matrix: npt.ArrayLike, wheel_rates: npt.ArrayLike) -> float:
    """Encoder yaw rate ``F[2] @ phi_dot`` in rad/s (eq 24, corrected as eq 23).

    Raises:
        ValueError: for wrong shapes or non-finite inputs.
    """
    row = _forward(forward_matrix)[2]
    # eq. (24), corrected as eq (23): docs/equations.md "Observers"
    return float(row @ finite_array(wheel_rates, "wheel_rates", (4,)))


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
        # eq. (19), corrected: docs/equations.md "Numerics"
        phi_dot = self._wheel_rates.update(t, phi)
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
        self._position.update(t, v_world)  # eq. (25), unequal steps: docs/equations.md "Numerics"
