"""Encoder and IMU sensor models (numpy only, seeded; docs/plant.md "Sensor models").

* :class:`EncoderModel`: an incremental encoder of R pulses per revolution per wheel.
  The counter is zero at the plant's start (wheel angle 0). Each sample, the pulses the
  wheel crossed since the last sample are counted, each one missed with probability
  ``missed_pulse_probability``; the reported angle is ``phi = 2 pi eta / R`` (eq 18).
  With no noise the count is ``floor(phi R / 2 pi)``, so the error is in [0, 2 pi / R).
  A whole sample is dropped with probability ``dropout_probability`` (the counter still
  counts: only the message is lost).
* :class:`ImuModel`: a gyro (true body rate + constant yaw-rate bias + white noise), an
  accelerometer (specific force in base_link: the mean acceleration over the sample
  interval, ``delta v / delta t`` of the true world velocity, minus gravity, so a level
  robot at rest reads +g on z, REP-145), and an absolute yaw reference ("inclinometer",
  docs/equations.md erratum 11: compass-like, true yaw + white noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, all_finite
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_core.robot_config import STANDARD_GRAVITY_M_S2

#: Independent random streams of one ``seed`` (``default_rng([seed, stream])``).
ENCODER_STREAM = 1
IMU_STREAM = 2


def make_rng(seed: int, stream: int) -> np.random.Generator:
    """A numpy Generator for one noise source: same ``seed``, distinct ``stream``."""
    return np.random.default_rng([seed, stream])


def _probability(name: str, value: float) -> None:
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise ValueError(f"{name} must be in [0, 1), got {value}")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class EncoderNoise:
    """Encoder faults: each pulse missed, and each sample dropped, with these probabilities."""

    missed_pulse_probability: float = 0.0
    dropout_probability: float = 0.0

    def __post_init__(self) -> None:
        """Raises ValueError for a probability outside [0, 1)."""
        _probability("missed_pulse_probability", self.missed_pulse_probability)
        _probability("dropout_probability", self.dropout_probability)


class EncoderModel:
    """Quantised wheel angles from true angles (eq 18).

    Args:
        pulses_per_rev: R, pulses per wheel revolution.
        wheel_count: number of wheels measured.
        noise: fault probabilities (default: none).
        rng: the noise source (only drawn from when a probability is non-zero).
    """

    def __init__(self, pulses_per_rev: int, wheel_count: int, noise: EncoderNoise | None = None,
                 rng: np.random.Generator | None = None) -> None:
        if pulses_per_rev < 1 or wheel_count < 1:
            raise ValueError(f"need R >= 1 and wheels >= 1, got {pulses_per_rev}, {wheel_count}")
        self.pulses_per_rev = pulses_per_rev
        self.noise = noise or EncoderNoise()
        self._rng = rng or make_rng(0, ENCODER_STREAM)
        self._crossed = np.zeros(wheel_count, dtype=np.int64)  # floor(phi R / 2 pi) so far
        self._count = np.zeros(wheel_count, dtype=np.int64)    # eta, the counter

    @property
    def resolution_rad(self) -> float:
        """One pulse, 2 pi / R (rad)."""
        return 2.0 * math.pi / self.pulses_per_rev

    def measure(self, true_angles_rad: ArrayLike) -> FloatArray | None:
        """Count the pulses up to ``true_angles_rad`` (wheel_count,) rad.

        Returns:
            (wheel_count,) measured angles 2 pi eta / R (rad), or None for a dropped sample.

        Raises:
            ValueError: for a wrong shape or non-finite angles (the counter is unchanged).
        """
        angles = np.asarray(true_angles_rad, dtype=np.float64)
        if angles.shape != self._count.shape or not all_finite(angles):
            raise ValueError(f"need {self._count.size} finite angles, got {true_angles_rad!r}")
        crossed = np.floor(angles / self.resolution_rad).astype(np.int64)
        delta = crossed - self._crossed
        self._crossed = crossed
        if self.noise.missed_pulse_probability > 0.0:
            missed = self._rng.binomial(np.abs(delta), self.noise.missed_pulse_probability)
            delta = delta - np.sign(delta) * missed
        self._count += delta
        if (self.noise.dropout_probability > 0.0
                and self._rng.random() < self.noise.dropout_probability):
            return None
        # eq. (18): phi = 2 pi eta / R
        return self._count.astype(np.float64) * self.resolution_rad

    def reset_counters(self) -> None:
        """Zero the counters eta, as an encoder driver does when it restarts; the wheels'
        motion from here on is counted from 0."""
        self._count[:] = 0


@dataclass(frozen=True)
class ImuNoise:
    """IMU errors (all standard deviations are per sample, white).

    Attributes:
        gyro_bias_rad_s: constant bias of the yaw-rate (z) gyro (rad/s).
        gyro_noise_std_rad_s: white noise on each gyro axis (rad/s).
        accel_noise_std_m_s2: white noise on each accelerometer axis (m/s^2).
        yaw_noise_std_rad: white noise on the absolute yaw (rad).
    """

    gyro_bias_rad_s: float = 0.0
    gyro_noise_std_rad_s: float = 0.0
    accel_noise_std_m_s2: float = 0.0
    yaw_noise_std_rad: float = 0.0

    def __post_init__(self) -> None:
        """Raises ValueError for a negative or non-finite standard deviation or bias."""
        if not math.isfinite(self.gyro_bias_rad_s):
            raise ValueError(f"gyro_bias_rad_s must be finite, got {self.gyro_bias_rad_s}")
        _non_negative("gyro_noise_std_rad_s", self.gyro_noise_std_rad_s)
        _non_negative("accel_noise_std_m_s2", self.accel_noise_std_m_s2)
        _non_negative("yaw_noise_std_rad", self.yaw_noise_std_rad)


@dataclass(frozen=True)
class ImuSample:
    """One IMU output, in base_link.

    Attributes:
        time_s: sample time (s).
        angular_velocity_rad_s: (3,) gyro.
        linear_acceleration_m_s2: (3,) accelerometer (specific force; +g on z at rest).
        yaw_rad: absolute yaw, wrapped to [-pi, pi).
    """

    time_s: float
    angular_velocity_rad_s: FloatArray
    linear_acceleration_m_s2: FloatArray
    yaw_rad: float

    @property
    def orientation_xyzw(self) -> FloatArray:
        """(4,) quaternion of the absolute yaw (roll and pitch are not measured: 0)."""
        return np.array([0.0, 0.0, math.sin(self.yaw_rad / 2.0), math.cos(self.yaw_rad / 2.0)])


def rotation_from_quaternion(q_xyzw: ArrayLike) -> FloatArray:
    """(3, 3) rotation matrix (world from body) of a quaternion (x, y, z, w), normalised."""
    x, y, z, w = np.asarray(q_xyzw, dtype=np.float64) / np.linalg.norm(q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


class ImuModel:
    """IMU outputs from the true pose and body twist.

    Args:
        noise: error model (default: exact).
        rng: the noise source.
        gravity_m_s2: magnitude of gravity along world -z (m/s^2).
    """

    def __init__(self, noise: ImuNoise | None = None, rng: np.random.Generator | None = None,
                 gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> None:
        _non_negative("gravity_m_s2", gravity_m_s2)
        self.noise = noise or ImuNoise()
        self._rng = rng or make_rng(0, IMU_STREAM)
        self._gravity = np.array([0.0, 0.0, gravity_m_s2])
        self._last: tuple[float, FloatArray] | None = None  # (t, world velocity)

    def measure(self, time_s: float, orientation_xyzw: ArrayLike,
                linear_velocity_body_m_s: ArrayLike,
                angular_velocity_body_rad_s: ArrayLike) -> ImuSample | None:
        """One sample from the truth at ``time_s``.

        Returns:
            The sample, or None for a time that does not advance. The first sample has no
            velocity difference to take: its accelerometer reads gravity only (the plant
            starts at rest), so the IMU publishes from the first truth sample on, as the
            lockstep chain needs (docs/lockstep.md).
        """
        world_from_body = rotation_from_quaternion(orientation_xyzw)
        velocity_world = world_from_body @ np.asarray(linear_velocity_body_m_s, dtype=np.float64)
        last, self._last = self._last, (time_s, velocity_world)
        if last is not None and time_s <= last[0]:
            return None
        accel_world = (np.zeros(3) if last is None
                       else (velocity_world - last[1]) / (time_s - last[0]))
        specific_force = world_from_body.T @ (accel_world + self._gravity)
        n = self.noise
        gyro = np.asarray(angular_velocity_body_rad_s, dtype=np.float64) + np.array(
            [0.0, 0.0, n.gyro_bias_rad_s])
        if n.gyro_noise_std_rad_s > 0.0:
            gyro = gyro + self._rng.normal(0.0, n.gyro_noise_std_rad_s, 3)
        if n.accel_noise_std_m_s2 > 0.0:
            specific_force = specific_force + self._rng.normal(0.0, n.accel_noise_std_m_s2, 3)
        yaw = math.atan2(world_from_body[1, 0], world_from_body[0, 0])
        if n.yaw_noise_std_rad > 0.0:
            yaw += float(self._rng.normal(0.0, n.yaw_noise_std_rad))
        return ImuSample(time_s=time_s, angular_velocity_rad_s=gyro,
                         linear_acceleration_m_s2=specific_force, yaw_rad=wrap_angle(yaw))


class SampleDecimator:
    """Picks samples of an input stream to output at about ``rate_hz`` (by stamp).

    A sample is output once its stamp reaches the next due time; due times advance by one
    period, so the mean output rate is ``rate_hz`` when the input is faster, and every
    sample passes when the input is slower.
    """

    #: Stamps within this of the due time count as due (s).
    TOLERANCE_S = 1e-6

    def __init__(self, rate_hz: float) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.period_s = 1.0 / rate_hz
        self._due: float | None = None

    def due(self, time_s: float) -> bool:
        """True if the sample stamped ``time_s`` is to be output."""
        if self._due is not None and time_s < self._due - 2.0 * self.period_s:
            self._due = None  # time went backwards (a restarted plant): start afresh
        if self._due is not None and time_s < self._due - self.TOLERANCE_S:
            return False
        behind = self._due is None or time_s - self._due >= self.period_s
        self._due = (time_s if behind or self._due is None else self._due) + self.period_s
        return True
