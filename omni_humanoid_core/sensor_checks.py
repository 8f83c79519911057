"""Plausibility of raw sensor samples before the observer uses them (pure).

One bad sample must not move the estimate. Two checks, each with a reason the observer
node counts and reports on /diagnostics:

* :class:`EncoderPlausibility`: a wheel-angle sample whose implied wheel speed exceeds
  the motor limit (with a margin) is rejected. When the samples after it continue from
  the jump (the encoder counters were reset, or re-zeroed after a reconnect), the jump
  is a *reset*: the odometry is re-baselined instead of integrating it. The wheel angles
  it is given then continue from the last accepted ones, advanced by the last accepted
  rate over the rejected interval.
* :func:`imu_fields`: which fields of a sensor_msgs/Imu sample to use. A covariance
  whose first element is -1 marks the field as not provided (the sensor_msgs/Imu
  convention, which robot_localization follows), and a field with a negative variance on
  its diagonal is invalid here (robot_localization takes the absolute value instead);
  either way the field is ignored and the rest of the sample is used.

Non-finite values and stamps that do not increase are the observer's own checks
(``observer.FusionObserver``); :class:`Verdict` names every outcome.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
import numpy.typing as npt

from omni_humanoid_core.checks import FloatArray


class Verdict(Enum):
    """What became of one sensor sample; true (in ``if``) when the sample was used."""

    ACCEPTED = "accepted"
    REBASELINED = "counter_reset"  # used, after re-baselining a reset
    FIELD_IGNORED = "field_ignored"  # used, without one or more invalid fields
    NON_FINITE = "non_finite"
    MALFORMED = "malformed"  # wrong names or lengths, undecodable
    DROPOUT = "dropout"  # a sample published without values ("not measured")
    OUT_OF_ORDER = "out_of_order"
    IMPLAUSIBLE_JUMP = "implausible_jump"
    WAITING = "waiting_for_initial_yaw"
    FOREIGN = "foreign_publisher"  # from a publisher other than the stream's (stream_gate)
    STAMP_JUMP = "stamp_jump"  # stamped far after the stream, not (yet) confirmed

    @property
    def used(self) -> bool:
        """The sample updated the estimate."""
        return self in (Verdict.ACCEPTED, Verdict.REBASELINED, Verdict.FIELD_IGNORED)

    def __bool__(self) -> bool:
        return self.used


class EncoderPlausibility:
    """Rejects wheel-angle jumps faster than the motors can turn; re-baselines resets.

    Args:
        max_rate_rad_s: the fastest plausible wheel speed (the motor limit times a
            margin), rad/s.

    Example:
        >>> check = EncoderPlausibility(max_rate_rad_s=45.0)
        >>> check.check(0.000, np.array([10.0, 10.0, 10.0, 10.0]))[0].value
        'accepted'
        >>> check.check(0.004, np.array([10.1, 10.1, 10.1, 10.1]))[0].value  # 25 rad/s
        'accepted'
        >>> check.check(0.008, np.zeros(4))[0].value  # 2500 rad/s: rejected
        'implausible_jump'
        >>> verdict, angles = check.check(0.012, np.full(4, 0.1))  # continues from 0: reset
        >>> verdict.value, np.round(angles, 3).tolist()  # 10.1 + 25 rad/s * 8 ms
        ('counter_reset', [10.3, 10.3, 10.3, 10.3])
    """

    def __init__(self, max_rate_rad_s: float) -> None:
        if not (np.isfinite(max_rate_rad_s) and max_rate_rad_s > 0.0):
            raise ValueError(f"max_rate_rad_s must be positive, got {max_rate_rad_s}")
        self.max_rate_rad_s = float(max_rate_rad_s)
        self._offset = np.zeros(4)
        self._last: tuple[float, FloatArray] | None = None  # (t, raw angles) last used
        self._rate = np.zeros(4)  # the last used interval's rate, rad/s
        self._suspect: tuple[float, FloatArray] | None = None  # the rejected jump
        #: Resets re-baselined so far.
        self.resets = 0

    def _plausible(self, t0: float, phi0: FloatArray, t1: float, phi1: FloatArray) -> bool:
        return bool(np.all(np.abs(phi1 - phi0) <= self.max_rate_rad_s * (t1 - t0)))

    def check(self, t: float, raw: FloatArray) -> tuple[Verdict, FloatArray | None]:
        """Check a finite (4,) sample at ``t`` (later than every earlier one).

        Returns the verdict and, for a used sample, the wheel angles to integrate (the
        raw angles minus the offset of the resets so far).
        """
        if self._last is None:
            self._last = (t, raw)
            return Verdict.ACCEPTED, raw - self._offset
        t_last, phi_last = self._last
        if self._plausible(t_last, phi_last, t, raw):
            self._rate = (raw - phi_last) / (t - t_last)
            self._last, self._suspect = (t, raw), None
            return Verdict.ACCEPTED, raw - self._offset
        suspect = self._suspect
        if suspect is not None and self._plausible(*suspect, t, raw):
            # A reset: the stream goes on from the jump. Continue from the last used
            # angles at the last used rate instead of integrating the jump.
            predicted = (phi_last - self._offset) + self._rate * (t - t_last)
            self._offset = raw - predicted
            self._last, self._suspect = (t, raw), None
            self.resets += 1
            return Verdict.REBASELINED, predicted
        self._suspect = (t, raw)
        return Verdict.IMPLAUSIBLE_JUMP, None


@dataclass(frozen=True)
class ImuFields:
    """Which fields of an Imu sample are usable.

    Attributes:
        orientation: the absolute yaw may be used.
        angular_velocity: the gyro rate may be used.
        linear_acceleration: the accelerometer may be used.
    """

    orientation: bool
    angular_velocity: bool
    linear_acceleration: bool

    @property
    def complete(self) -> bool:
        """Every field is usable."""
        return self.orientation and self.angular_velocity and self.linear_acceleration


def _usable(covariance: Sequence[float] | npt.NDArray[np.float64]) -> bool:
    cov = np.asarray(covariance, dtype=np.float64).ravel().tolist()
    if len(cov) != 9 or cov[0] == -1.0:  # REP-145 / sensor_msgs: -1 = field not provided
        return False
    return all(map(math.isfinite, cov)) and cov[0] >= 0.0 and cov[4] >= 0.0 and cov[8] >= 0.0


def imu_fields(orientation_covariance: Sequence[float] | npt.NDArray[np.float64],
               angular_velocity_covariance: Sequence[float] | npt.NDArray[np.float64],
               linear_acceleration_covariance: Sequence[float] | npt.NDArray[np.float64],
               ) -> ImuFields:
    """The usable fields of an Imu sample from its three row-major 3x3 covariances.

    Example:
        >>> good, absent = [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4], [-1.0] + [0.0] * 8
        >>> imu_fields(good, good, good).complete
        True
        >>> imu_fields(absent, good, [1e-4, 0, 0, 0, -1.0, 0, 0, 0, 1e-4])
        ImuFields(orientation=False, angular_velocity=True, linear_acceleration=False)
    """
    return ImuFields(
        orientation=_usable(orientation_covariance),
        angular_velocity=_usable(angular_velocity_covariance),
        linear_acceleration=_usable(linear_acceleration_covariance),
    )
