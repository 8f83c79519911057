"""Encoder and IMU observers of the base: paper Section 4, eqs 18-27.

Pure numpy; every function takes its timestamps explicitly and never reads a clock.
The base model is not hard-coded: the encoder observers take the (3, 4) forward matrix
``F`` with ``(vx, vy, wz) = F @ phi_dot`` (body twist from wheel rates), for example
``BaseKinematics.forward_matrix`` from :mod:`omni_humanoid_control.core.kinematics`.

Errata followed here (see ``docs/equations.md``):

- PAPER_NOTES 3: wheel rates use the corrected three-point derivative of
  :mod:`omni_humanoid_control.core.numerics` instead of eq (19)'s s^2 denominator.
- PAPER_NOTES 5: eqs (21)-(22) swap sin and cos against K (eq 14) and lack the
  least-squares factor; the velocity observer is ``F @ phi_dot`` (least squares of the
  physical model: ``(vx, vy) = (r_eff / 2) K phi_dot`` for the 45-degree layout).
- PAPER_NOTES 4: eq (23) lacks 1/R. Encoder yaw is the third row of ``F`` applied to
  the wheel angles, ``-(r_eff / 4L) sum(phi_k)`` for the physical model, plus an offset
  so that it starts at the initial yaw; its rate (eq 24) is the same row on the rates.
- PAPER_NOTES 11: the paper's "inclinometer" angle theta_l is treated as an absolute
  yaw reference (like a compass or magnetometer) in the world frame, not as a tilt.
- Prop. 4 (eqs 26-27) averages angles; here the average is taken on the circle (see
  :func:`fuse_yaw`), and a variance-weighted mode is offered besides equal weights, as
  is a recursive one (:class:`YawBiasFilter`: eq 26 with the gyro as the prediction).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import numpy as np
import numpy.typing as npt

from omni_humanoid_control.core.kinematics import OdometryCorrection, rotation, wrap_angle
from omni_humanoid_control.core.numerics import (
    BackwardDerivative,
    TrapezoidIntegrator,
    three_point_backward_derivative,
)

FloatArray = npt.NDArray[np.float64]


class FusionMode(Enum):
    """Weights of Prop. 4's yaw and yaw-rate fusion."""

    PAPER = "paper"  # eqs (26)-(27): equal weights 1/n
    VARIANCE = "variance"  # inverse-variance weights 1/sigma_i^2, normalised
    # eq (26) made recursive: a Kalman filter of yaw and gyro bias (YawBiasFilter)
    FILTER = "filter"


class Sensor(Enum):
    """The observer's input streams, as reported by ``FusionObserver.stale_sensors``."""

    ENCODERS = "encoders"
    IMU = "imu"


def _array(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array!r}")
    return array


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
    eta = np.asarray(pulses, dtype=np.float64)
    if not np.all(np.isfinite(eta)):
        raise ValueError(f"pulses must be finite, got {eta!r}")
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
            :func:`~omni_humanoid_control.core.numerics.three_point_backward_derivative`.
    """
    angles = pulses_to_angle(pulses, pulses_per_rev)  # eq. (18)
    return three_point_backward_derivative(times, angles)  # eqs. (19)-(20), PAPER_NOTES 3


def _forward(forward_matrix: npt.ArrayLike) -> FloatArray:
    return _array(forward_matrix, (3, 4), "forward_matrix")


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
    twist: FloatArray = _forward(forward_matrix) @ _array(wheel_rates, (4,), "wheel_rates")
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
    phi = _array(wheel_angles, (4,), "wheel_angles")
    return float(offset_rad + row @ phi)  # eq. (23), corrected: PAPER_NOTES 4


def encoder_yaw_rate(forward_matrix: npt.ArrayLike, wheel_rates: npt.ArrayLike) -> float:
    """Encoder yaw rate ``F[2] @ phi_dot`` in rad/s (eq 24, corrected as eq 23).

    Raises:
        ValueError: for wrong shapes or non-finite inputs.
    """
    row = _forward(forward_matrix)[2]
    return float(row @ _array(wheel_rates, (4,), "wheel_rates"))  # eq. (24), PAPER_NOTES 4


class GyroYawIntegrator:
    """Yaw from the gyro's z rate by online trapezoid integration (Def. 3, eq 25).

    Args:
        initial_yaw_rad: the yaw at the first sample.
    """

    def __init__(self, initial_yaw_rad: float = 0.0) -> None:
        self._integral = TrapezoidIntegrator(initial_yaw_rad)

    @property
    def yaw_rad(self) -> float:
        """The integrated yaw in rad, not wrapped."""
        return float(self._integral.value)

    def reset(self, yaw_rad: float) -> None:
        """Restart at ``yaw_rad``; the next sample starts a new segment."""
        self._integral.reset(yaw_rad)

    def update(self, t: float, rate_rad_s: float) -> float:
        """Add a gyro sample (time in s, z rate in rad/s) and return the yaw in rad.

        Raises:
            ValueError: for a non-finite input or ``t`` not after the previous sample.
        """
        return float(self._integral.update(t, rate_rad_s))  # Def. 3, eq. (25), PAPER_NOTES 6


def fusion_weights(variances: npt.ArrayLike, mode: FusionMode) -> FloatArray:
    """Normalised fusion weights of n sensors (Prop. 4).

    Args:
        variances: (n,) sensor variances (any one unit squared), positive.
        mode: PAPER gives 1/n each (eqs 26-27); VARIANCE gives ``(1/s_i^2) / sum(1/s^2)``.

    Returns:
        (n,) weights summing to 1.

    Raises:
        ValueError: for no sensors or a variance that is not positive and finite.
    """
    var = np.asarray(variances, dtype=np.float64)
    if var.ndim != 1 or var.size == 0:
        raise ValueError(f"variances must be a non-empty (n,) array, got shape {var.shape}")
    if not np.all(np.isfinite(var)) or np.any(var <= 0.0):
        raise ValueError(f"variances must be positive and finite, got {var.tolist()}")
    if mode is FusionMode.PAPER:
        return np.full(var.size, 1.0 / var.size)  # eqs. (26)-(27): weights 1/3 for 3 sensors
    inverse = 1.0 / var
    weights: FloatArray = inverse / inverse.sum()
    return weights


def _weighted(
    values: npt.ArrayLike, variances: npt.ArrayLike, mode: FusionMode
) -> tuple[FloatArray, FloatArray, float]:
    weights = fusion_weights(variances, mode)
    x = _array(values, weights.shape, "values")
    # variance of sum(w_i x_i) for independent errors; 1/sum(1/s^2) in VARIANCE mode
    fused_variance = float(weights**2 @ np.asarray(variances, dtype=np.float64))
    return x, weights, fused_variance


def fuse_yaw(
    angles_rad: npt.ArrayLike, variances_rad2: npt.ArrayLike, *, mode: FusionMode
) -> tuple[float, float]:
    """Weighted mean of n yaw estimates on the circle (Prop. 4, eq 26).

    A plain average fails at the wrap: 179 and -179 degrees would give 0. Here the
    reference ``m = atan2(sum w sin a, sum w cos a)`` (the mean of unit vectors) is
    refined by the weighted mean of the wrapped differences, ``m + sum w wrap(a - m)``.
    For estimates within pi of each other this is exactly the linear weighted mean
    (so the inverse-variance weights give the minimum-variance estimate), wherever
    the estimates sit on the circle.

    Example:
        >>> yaw, _ = fuse_yaw(np.radians([179.0, -179.0]), [1.0, 1.0], mode=FusionMode.PAPER)
        >>> round(math.degrees(yaw), 6)
        180.0

    Args:
        angles_rad: (n,) yaw estimates in rad, wrapped or not.
        variances_rad2: (n,) their variances in rad^2.
        mode: PAPER (equal weights, eq 26) or VARIANCE (weights 1/sigma_i^2).

    Returns:
        ``(yaw, variance)``: the fused yaw in (-pi, pi] rad, and its variance
        ``sum(w_i^2 sigma_i^2)`` in rad^2 for independent errors (in VARIANCE mode
        this is ``1 / sum(1/sigma_i^2)``).

    Raises:
        ValueError: for mismatched shapes, non-finite angles, bad variances, or
            estimates whose unit vectors cancel (no defined mean, e.g. 0 and pi).
    """
    a, w, fused_variance = _weighted(angles_rad, variances_rad2, mode)
    sin_sum = float(w @ np.sin(a))
    cos_sum = float(w @ np.cos(a))
    if math.hypot(sin_sum, cos_sum) < 1e-9:
        raise ValueError(f"yaw estimates {a.tolist()} cancel on the circle; no mean")
    reference = math.atan2(sin_sum, cos_sum)
    yaw = wrap_angle(reference + float(w @ wrap_angle(a - reference)))  # eq. (26), Prop. 4
    return yaw, fused_variance


def fuse_rate(
    rates: npt.ArrayLike, variances: npt.ArrayLike, *, mode: FusionMode
) -> tuple[float, float]:
    """Weighted mean of n yaw-rate estimates (Prop. 4, eq 27).

    Args:
        rates: (n,) yaw rates in rad/s.
        variances: (n,) their variances in (rad/s)^2.
        mode: PAPER (equal weights, eq 27) or VARIANCE (weights 1/sigma_i^2).

    Returns:
        ``(rate, variance)`` in rad/s and (rad/s)^2, as :func:`fuse_yaw`.

    Raises:
        ValueError: for mismatched shapes, non-finite rates or bad variances.
    """
    x, w, fused_variance = _weighted(rates, variances, mode)
    return float(w @ x), fused_variance  # eq. (27), Prop. 4


@dataclass(frozen=True)
class SensorVariances:
    """Variances of the three yaw and three yaw-rate sources used by the fusion.

    In PAPER mode they do not change the estimate, only its reported variance.

    Attributes:
        yaw_encoder_rad2, yaw_absolute_rad2, yaw_gyro_rad2: yaw variances in rad^2.
        rate_encoder, rate_absolute, rate_gyro: yaw-rate variances in (rad/s)^2; the
            absolute one is that of the derivative of the absolute yaw (eq 27).
    """

    yaw_encoder_rad2: float
    yaw_absolute_rad2: float
    yaw_gyro_rad2: float
    rate_encoder: float
    rate_absolute: float
    rate_gyro: float

    def __post_init__(self) -> None:
        """Raise ValueError for a variance that is not positive and finite."""
        for name, value in vars(self).items():
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"SensorVariances.{name} must be positive, got {value}")


@dataclass(frozen=True)
class Estimate:
    """The fused state of the base.

    Attributes:
        t: time of the newest accepted sample, s.
        x, y: position in ``odom``, m, carried from the newest encoder sample to ``t`` at
            the current velocity.
        yaw: fused yaw in (-pi, pi], rad (eq 26).
        vx, vy: velocity in ``odom``, m/s (encoder twist rotated by the fused yaw).
        wz: fused yaw rate, rad/s (eq 27).
        vx_body, vy_body: velocity in ``base_link``, m/s (Prop. 3).
        ax, ay: acceleration in ``odom``, m/s^2 (accelerometer rotated by the fused yaw).
        yaw_var: variance of ``yaw``, rad^2; wz_var: variance of ``wz``, (rad/s)^2,
            ``inf`` while no rate has been measured (then ``wz`` is 0).
    """

    t: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    wz: float
    vx_body: float
    vy_body: float
    ax: float
    ay: float
    yaw_var: float
    wz_var: float


class YawBiasFilter:
    """FILTER mode's yaw: eq (26) made recursive, as a two-state Kalman filter.

    State: yaw (rad, unwrapped) and gyro bias (rad/s). Each IMU sample predicts the yaw
    with the gyro rate minus the bias, integrated by the trapezoid rule over the interval
    (Def. 3, eq 25), then fuses the prediction with the absolute yaw by inverse variance:
    eq (26) for two sources, with the prediction's variance in place of a constant. The
    absolute yaw also makes the bias observable while the base moves, where the
    zero-velocity update of the other modes sees nothing. The encoder yaw (eq 23) is left
    out: its slip error never decays, and a recursive filter would keep a share of it for
    good (1.5 mrad on four_points, noise-free); its rate still enters eq (27).

    Args:
        yaw_rad, yaw_var_rad2: the initial yaw and its variance.
        yaw_process_std_rad_sqrt_s: the yaw's random walk from gyro noise, rad/sqrt(s).
        bias_process_std_rad_s_sqrt_s: the bias's random walk, rad/s/sqrt(s).
        bias_std_rad_s: the initial bias's std (the bias starts at 0).

    Raises:
        ValueError: for non-finite values or non-positive stds.
    """

    def __init__(self, yaw_rad: float, yaw_var_rad2: float,
                 yaw_process_std_rad_sqrt_s: float, bias_process_std_rad_s_sqrt_s: float,
                 bias_std_rad_s: float = 0.02) -> None:
        for name, value in (("yaw_var_rad2", yaw_var_rad2),
                            ("yaw_process_std_rad_sqrt_s", yaw_process_std_rad_sqrt_s),
                            ("bias_process_std_rad_s_sqrt_s", bias_process_std_rad_s_sqrt_s),
                            ("bias_std_rad_s", bias_std_rad_s)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        if not math.isfinite(yaw_rad):
            raise ValueError(f"yaw_rad must be finite, got {yaw_rad}")
        self._x = np.array([yaw_rad, 0.0])
        self._p = np.diag([yaw_var_rad2, bias_std_rad_s**2])
        self._q = np.array([yaw_process_std_rad_sqrt_s, bias_process_std_rad_s_sqrt_s]) ** 2
        self._last: tuple[float, float] | None = None  # (t, gyro rate)

    @property
    def yaw_rad(self) -> float:
        """The filtered yaw, rad, not wrapped."""
        return float(self._x[0])

    @property
    def yaw_var_rad2(self) -> float:
        """Its variance, rad^2."""
        return float(self._p[0, 0])

    @property
    def bias_rad_s(self) -> float:
        """The estimated gyro bias, rad/s."""
        return float(self._x[1])

    def update(self, t: float, gyro_rad_s: float, absolute_yaw_rad: float,
               absolute_var_rad2: float) -> float:
        """Predict to ``t`` with the gyro, correct with the absolute yaw; return the yaw.

        The first call has no interval to predict over: it only corrects.
        """
        if self._last is not None:
            t0, gyro0 = self._last
            dt = t - t0
            # Def. 3, eq (25): trapezoid of the bias-corrected rate over the interval
            self._x[0] += dt * (0.5 * (gyro0 + gyro_rad_s) - self._x[1])
            f = np.array([[1.0, -dt], [0.0, 1.0]])
            self._p = f @ self._p @ f.T + np.diag(self._q * dt)
        self._last = (t, gyro_rad_s)
        # eq (26) for the prediction and the absolute yaw by inverse variance (Kalman gain)
        innovation = wrap_angle(absolute_yaw_rad - self._x[0])
        gain = self._p[:, 0] / (self._p[0, 0] + absolute_var_rad2)
        self._x += gain * innovation
        self._p -= np.outer(gain, self._p[0, :])
        return float(self._x[0])


class FusionObserver:
    """Online observer fusing wheel encoders and an IMU (eqs 18-27).

    Each source is held at its latest sample between updates (zero-order hold):

    - encoders (:meth:`update_encoders`): wheel angles give the encoder yaw (eq 23) and,
      through the backward derivative (eq 19), the body twist (Prop. 3) and its yaw
      rate (eq 24);
    - IMU (:meth:`update_imu`): the gyro rate, integrated to a yaw (Def. 3, eq 25); the
      absolute yaw (the paper's "inclinometer", PAPER_NOTES 11: a compass-like yaw in the
      ``odom`` frame) and its backward derivative; the body acceleration.

    Yaw and yaw rate are fused over the sources received so far (Prop. 4). The position
    is the trapezoid integral (eq 25) of the body velocity rotated into ``odom`` by the
    fused yaw, updated at each encoder sample; the first interval uses the two-point
    velocity, which gives that interval's encoder displacement exactly.

    Initialisation: the initial yaw is ``initial_pose``'s, or else the first absolute-yaw
    sample's; encoder samples before it are ignored. The encoder yaw gets an offset so
    that it starts at the initial yaw, and the gyro yaw starts there.

    Rejection: a sample with a non-finite field, or a stamp not later than the previous
    sample of the same sensor, is rejected: the update returns ``False`` and the state is
    unchanged. A wrong array shape is a programming error and raises ValueError.

    Not modelled: the variance of position and velocity, and the growth of the
    encoder and gyro yaw variances with distance and time (they are constants).

    Args:
        forward_matrix: (3, 4) F with body twist ``(vx, vy, wz) = F @ phi_dot``.
        variances: the sources' variances (used for weights in VARIANCE mode).
        mode: PAPER (equal weights, eqs 26-27) or VARIANCE (inverse-variance weights).
        initial_pose: ``(x m, y m, yaw rad)`` in ``odom``; if None, ``(0, 0)`` and the
            first absolute yaw.
        gyro_bias_time_constant_s: zero-velocity update of the gyro bias. While the
            encoders say the base stands still (body speed below ``REST_SPEED_M_S`` and
            yaw rate below ``REST_RATE_RAD_S``), the gyro reading is the bias, which is
            tracked with this time constant and subtracted before Def. 3's integral.
            0 turns it off (the paper integrates the raw rate, which drifts by the bias).
        encoder_rate_stride: the three points of eq (19) are this many encoder samples
            apart (1: consecutive samples). At 250 Hz one 2048-pulse count is 0.77 rad/s of
            rate; a stride of 5 spreads it over 20 ms, for five times less quantisation
            noise and about 20 ms more lag.
        odometry_correction: the calibrated direction dependence of the encoder
            translation (robot.yaml ``odometry_direction_table_deg``), applied to the
            body velocity before it is published and integrated; None = identity.
        yaw_process_std_rad_sqrt_s, bias_process_std_rad_s_sqrt_s: FILTER mode only:
            :class:`YawBiasFilter`'s process noise of the yaw (gyro noise, rad/sqrt(s))
            and of the gyro bias (its random walk, rad/s/sqrt(s)).

    Raises:
        ValueError: for a bad forward matrix or non-finite initial pose.
    """

    #: Encoder body speed (m/s) and yaw rate (rad/s) below which the base is at rest.
    REST_SPEED_M_S = 0.01
    REST_RATE_RAD_S = 0.01

    def __init__(
        self,
        forward_matrix: npt.ArrayLike,
        variances: SensorVariances,
        *,
        mode: FusionMode = FusionMode.PAPER,
        initial_pose: tuple[float, float, float] | None = None,
        gyro_bias_time_constant_s: float = 0.0,
        encoder_rate_stride: int = 1,
        odometry_correction: OdometryCorrection | None = None,
        yaw_process_std_rad_sqrt_s: float = 0.005,
        bias_process_std_rad_s_sqrt_s: float = 0.001,
    ) -> None:
        self._filter_noise = (yaw_process_std_rad_sqrt_s, bias_process_std_rad_s_sqrt_s)
        YawBiasFilter(0.0, 1.0, *self._filter_noise)  # validates the two stds
        self._filter: YawBiasFilter | None = None
        if encoder_rate_stride < 1:
            raise ValueError(f"encoder_rate_stride must be >= 1, got {encoder_rate_stride}")
        self._stride = int(encoder_rate_stride)
        self._encoder_history: deque[tuple[float, FloatArray]] = deque(
            maxlen=2 * self._stride + 1)
        if not (math.isfinite(gyro_bias_time_constant_s) and gyro_bias_time_constant_s >= 0.0):
            raise ValueError("gyro_bias_time_constant_s must be >= 0, got "
                             f"{gyro_bias_time_constant_s}")
        self._bias_tau = gyro_bias_time_constant_s
        self.gyro_bias_rad_s = 0.0
        self._forward = _forward(forward_matrix)
        self._correction = odometry_correction or OdometryCorrection.identity()
        self._variances = variances
        self._mode = mode
        start = (0.0, 0.0) if initial_pose is None else initial_pose[:2]
        self._yaw0 = None if initial_pose is None else float(initial_pose[2])
        self._position = TrapezoidIntegrator(_array(start, (2,), "initial_pose x, y"))
        if self._yaw0 is not None and not math.isfinite(self._yaw0):
            raise ValueError(f"initial yaw must be finite, got {self._yaw0}")
        self._gyro = GyroYawIntegrator(0.0 if self._yaw0 is None else self._yaw0)
        self._wheel_rates = BackwardDerivative()
        self._absolute_rate = BackwardDerivative()
        self._stamps: dict[Sensor, float] = {}
        self._encoder_offset: float | None = None
        self._encoder_yaw: float | None = None
        self._encoder_rate: float | None = None
        self._v_body = np.zeros(2)
        self._gyro_yaw: float | None = None
        self._gyro_rate: float | None = None
        self._absolute_yaw: float | None = None  # unwrapped, continuous
        self._absolute_yaw_rate: float | None = None
        self._accel_body = np.zeros(2)
        self._gyro_stamp: float | None = None

    def _at_rest(self) -> bool:
        """True when two or more encoder samples show the base standing still."""
        return (
            self._encoder_rate is not None
            and abs(self._encoder_rate) < self.REST_RATE_RAD_S
            and float(np.hypot(*self._v_body)) < self.REST_SPEED_M_S
        )

    def _accept(self, sensor: Sensor, t: float, *fields: npt.ArrayLike) -> bool:
        values = [np.asarray(f, dtype=np.float64) for f in (t, *fields)]
        if not all(np.all(np.isfinite(v)) for v in values):
            return False
        return sensor not in self._stamps or t > self._stamps[sensor]

    def update_encoders(self, t: float, wheel_angles: npt.ArrayLike) -> bool:
        """Add a wheel-angle sample.

        Args:
            t: sample time in s.
            wheel_angles: (4,) phi in rad, in the forward matrix's wheel order.

        Returns:
            True if used; False if rejected (class docstring) or waiting for the
            initial yaw.

        Raises:
            ValueError: if ``wheel_angles`` does not have shape (4,).
        """
        phi = np.asarray(wheel_angles, dtype=np.float64)
        if phi.shape != (4,):
            raise ValueError(f"wheel_angles must have shape (4,), got {phi.shape}")
        if self._yaw0 is None or not self._accept(Sensor.ENCODERS, t, phi):
            return False
        previous_t = self._stamps.get(Sensor.ENCODERS)
        self._stamps[Sensor.ENCODERS] = t
        if self._encoder_offset is None:
            self._encoder_offset = self._yaw0 - float(self._forward[2] @ phi)
        self._encoder_yaw = encoder_yaw(self._forward, phi, self._encoder_offset)  # eq. (23)
        phi_dot = self._wheel_rates.update(t, phi)  # eq. (19), corrected: PAPER_NOTES 3
        if phi_dot is None:
            return True
        self._encoder_history.append((t, phi))
        smooth = phi_dot
        if self._stride > 1 and len(self._encoder_history) == self._encoder_history.maxlen:
            (t0, p0), (t1, p1), (t2, p2) = (self._encoder_history[i]
                                            for i in (0, self._stride, -1))
            # eq. (19), corrected, on samples `stride` apart: the published velocity
            smooth = three_point_backward_derivative((t0, t1, t2), np.stack((p0, p1, p2)))
        first_velocity = self._encoder_rate is None
        fine = encoder_body_twist(self._forward, phi_dot)  # Prop. 3, eqs. (21)-(22), (24)
        twist = encoder_body_twist(self._forward, smooth)
        # the calibrated direction dependence of the rollers (not in the paper)
        fine[:2] = self._correction.apply(fine[:2])
        twist[:2] = self._correction.apply(twist[:2])
        self._v_body = twist[:2]
        self._encoder_rate = float(twist[2])
        # The position integrates the consecutive-sample rate, which follows the angles
        # closely; the strided rate is what the loops see as velocity.
        v_world = rotation(self._fused_yaw()[0]) @ fine[:2]
        if first_velocity and previous_t is not None:
            self._position.update(previous_t, v_world)  # the two-point rate holds since then
        self._position.update(t, v_world)  # eq. (25), PAPER_NOTES 6
        return True

    def update_imu(
        self, t: float, gyro_z_rad_s: float, absolute_yaw_rad: float, accel_body: npt.ArrayLike
    ) -> bool:
        """Add an IMU sample.

        Args:
            t: sample time in s.
            gyro_z_rad_s: gyro yaw rate in rad/s.
            absolute_yaw_rad: absolute yaw in ``odom`` (the paper's theta_l, PAPER_NOTES 11),
                rad, wrapped or not.
            accel_body: (2,) accelerometer (ax, ay) in ``base_link``, m/s^2.

        Returns:
            True if used; False if rejected (class docstring).

        Raises:
            ValueError: if ``accel_body`` does not have shape (2,).
        """
        accel = np.asarray(accel_body, dtype=np.float64)
        if accel.shape != (2,):
            raise ValueError(f"accel_body must have shape (2,), got {accel.shape}")
        if not self._accept(Sensor.IMU, t, gyro_z_rad_s, absolute_yaw_rad, accel):
            return False
        self._stamps[Sensor.IMU] = t
        if self._yaw0 is None:
            self._yaw0 = float(absolute_yaw_rad)
            self._gyro.reset(self._yaw0)
        if self._absolute_yaw is None:
            self._absolute_yaw = float(absolute_yaw_rad)
        else:  # unwrap, so that its derivative does not jump at +-pi
            self._absolute_yaw += wrap_angle(absolute_yaw_rad - self._absolute_yaw)
        rate = self._absolute_rate.update(t, self._absolute_yaw)  # d(theta_l)/dt of eq. (27)
        self._absolute_yaw_rate = None if rate is None else float(rate)
        previous_t = self._gyro_stamp
        self._gyro_stamp = t
        if self._mode is FusionMode.FILTER:
            if self._filter is None:
                self._filter = YawBiasFilter(self._absolute_yaw, self._variances.yaw_absolute_rad2,
                                             *self._filter_noise)
            self._filter.update(t, float(gyro_z_rad_s), self._absolute_yaw,
                                self._variances.yaw_absolute_rad2)
            self.gyro_bias_rad_s = self._filter.bias_rad_s
        elif self._bias_tau > 0.0 and previous_t is not None and self._at_rest():
            # Zero-velocity update: at rest the gyro reads its bias (first-order tracking).
            weight = min(1.0, (t - previous_t) / self._bias_tau)
            self.gyro_bias_rad_s += weight * (float(gyro_z_rad_s) - self.gyro_bias_rad_s)
        corrected = float(gyro_z_rad_s) - self.gyro_bias_rad_s
        self._gyro_yaw = self._gyro.update(t, corrected)  # Def. 3, eq. (25)
        self._gyro_rate = corrected
        self._accel_body = accel
        return True

    def _fused_yaw(self) -> tuple[float, float]:
        if self._filter is not None:
            return wrap_angle(self._filter.yaw_rad), self._filter.yaw_var_rad2
        v = self._variances
        sources = [
            (self._encoder_yaw, v.yaw_encoder_rad2),
            (self._absolute_yaw, v.yaw_absolute_rad2),
            (self._gyro_yaw, v.yaw_gyro_rad2),
        ]
        available = [(a, var) for a, var in sources if a is not None]
        angles, variances = zip(*available, strict=True)
        return fuse_yaw(angles, variances, mode=self._mode)  # eq. (26), Prop. 4

    def _fused_rate(self) -> tuple[float, float]:
        v = self._variances
        sources = [
            (self._encoder_rate, v.rate_encoder),
            (self._absolute_yaw_rate, v.rate_absolute),
            (self._gyro_rate, v.rate_gyro),
        ]
        available = [(r, var) for r, var in sources if r is not None]
        if not available:  # one encoder sample and no IMU yet: no rate measured
            return 0.0, math.inf
        rates, variances = zip(*available, strict=True)
        return fuse_rate(rates, variances, mode=self._mode)  # eq. (27), Prop. 4

    def estimate(self) -> Estimate | None:
        """The current fused estimate, or None before the first accepted sample.

        Velocities are zero until two encoder samples, and the acceleration until the
        first IMU sample.
        """
        if not self._stamps:
            return None
        t = max(self._stamps.values())
        yaw, yaw_var = self._fused_yaw()
        wz, wz_var = self._fused_rate()
        to_world = rotation(yaw)
        v_world = to_world @ self._v_body
        a_world = to_world @ self._accel_body
        # constant velocity from the newest encoder sample to t (zero-order hold)
        x, y = self._position.value + v_world * (t - self._stamps.get(Sensor.ENCODERS, t))
        return Estimate(
            t=t,
            x=float(x),
            y=float(y),
            yaw=yaw,
            vx=float(v_world[0]),
            vy=float(v_world[1]),
            wz=wz,
            vx_body=float(self._v_body[0]),
            vy_body=float(self._v_body[1]),
            ax=float(a_world[0]),
            ay=float(a_world[1]),
            yaw_var=yaw_var,
            wz_var=wz_var,
        )

    def stale_sensors(self, t_now: float, timeout: float) -> frozenset[Sensor]:
        """The sensors with no accepted sample in ``(t_now - timeout, t_now]``.

        A sensor never heard from is stale.

        Args:
            t_now: the current time in s (the caller's clock; this class reads none).
            timeout: the longest allowed age of a sample in s, positive.

        Raises:
            ValueError: if ``timeout`` is not positive and finite or ``t_now`` not finite.
        """
        if not math.isfinite(timeout) or timeout <= 0.0:
            raise ValueError(f"timeout must be positive and finite, got {timeout}")
        if not math.isfinite(t_now):
            raise ValueError(f"t_now must be finite, got {t_now}")
        return frozenset(
            s for s in Sensor if s not in self._stamps or t_now - self._stamps[s] >= timeout
        )
