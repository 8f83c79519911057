"""Yaw and yaw-rate fusion (Prop. 4, eqs 25-27), one strategy per fusion mode.

The observer holds the latest yaw and yaw rate of each source in :class:`YawSources`
(encoder: eqs 23-24; absolute yaw, the paper's "inclinometer", erratum 11: a
compass-like yaw in ``odom``, and its derivative; gyro: Def. 3's integral, eq 25, and
its rate). A :class:`YawFusion` strategy turns them into one yaw and one rate:

* :class:`WeightedFusion`, modes ``paper`` (equal weights, eqs 26-27 as printed) and
  ``variance`` (inverse-variance weights); the gyro bias is tracked by a zero-velocity
  update while the encoders show the base at rest;
* :class:`FilterFusion`, mode ``filter``: eq 26 made recursive, the two-state Kalman
  filter of :mod:`omni_humanoid_core.yaw_filter`, which estimates the bias itself.

Prop. 4 averages angles; here the average is taken on the circle (:func:`fuse_yaw`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

import numpy as np
import numpy.typing as npt

from omni_humanoid_core.checks import FloatArray, finite_array
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_core.numerics import TrapezoidIntegrator
from omni_humanoid_core.yaw_filter import YawBiasFilter


class FusionMode(Enum):
    """Weights of Prop. 4's yaw and yaw-rate fusion."""

    PAPER = "paper"  # eqs (26)-(27): equal weights 1/n
    VARIANCE = "variance"  # inverse-variance weights 1/sigma_i^2, normalised
    # eq (26) made recursive: a Kalman filter of yaw and gyro bias (YawBiasFilter)
    FILTER = "filter"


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
        return float(self._integral.update(t, rate_rad_s))  # Def. 3, eq. (25), erratum 6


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
    x = finite_array(values, "values", weights.shape)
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


@dataclass
class YawSources:
    """The latest yaw (rad) and yaw rate (rad/s) of each source; None until it has one.

    ``absolute_yaw_rad`` is unwrapped (continuous), so its derivative does not jump at pi.
    """

    encoder_yaw_rad: float | None = None
    absolute_yaw_rad: float | None = None
    gyro_yaw_rad: float | None = None
    encoder_rate_rad_s: float | None = None
    absolute_rate_rad_s: float | None = None
    gyro_rate_rad_s: float | None = None


class YawFusion(Protocol):
    """What the observer asks of a fusion mode."""

    #: The gyro bias (rad/s) subtracted before Def. 3's integral.
    gyro_bias_rad_s: float

    def observe_imu(self, t: float, previous_t: float | None, gyro_rad_s: float | None,
                    absolute_yaw_rad: float | None, at_rest: bool) -> None:
        """Take one IMU sample (before the bias-corrected gyro is integrated); a field
        the sample does not carry usably is None."""

    def yaw(self, sources: YawSources) -> tuple[float, float]:
        """The fused yaw in (-pi, pi] rad and its variance, rad^2."""

    def rate(self, sources: YawSources) -> tuple[float, float]:
        """The fused yaw rate, rad/s, and its variance; ``(0, inf)`` with no rate yet."""


def _fused_yaw(sources: YawSources, variances: SensorVariances, mode: FusionMode
               ) -> tuple[float, float]:
    v = variances
    candidates = [
        (sources.encoder_yaw_rad, v.yaw_encoder_rad2),
        (sources.absolute_yaw_rad, v.yaw_absolute_rad2),
        (sources.gyro_yaw_rad, v.yaw_gyro_rad2),
    ]
    available = [(a, var) for a, var in candidates if a is not None]
    angles, yaw_variances = zip(*available, strict=True)
    return fuse_yaw(angles, yaw_variances, mode=mode)  # eq. (26), Prop. 4


def _fused_rate(sources: YawSources, variances: SensorVariances, mode: FusionMode
                ) -> tuple[float, float]:
    v = variances
    candidates = [
        (sources.encoder_rate_rad_s, v.rate_encoder),
        (sources.absolute_rate_rad_s, v.rate_absolute),
        (sources.gyro_rate_rad_s, v.rate_gyro),
    ]
    available = [(r, var) for r, var in candidates if r is not None]
    if not available:  # one encoder sample and no IMU yet: no rate measured
        return 0.0, math.inf
    rates, rate_variances = zip(*available, strict=True)
    return fuse_rate(rates, rate_variances, mode=mode)  # eq. (27), Prop. 4


class WeightedFusion:
    """Modes ``paper`` and ``variance``: eqs (26)-(27) over the sources received so far.

    Args:
        mode: PAPER (weights 1/n) or VARIANCE (weights 1/sigma_i^2).
        variances: the sources' variances.
        bias_time_constant_s: zero-velocity update of the gyro bias: while the encoders
            say the base stands still, the gyro reading is the bias, tracked with this
            time constant. 0 turns it off (the paper integrates the raw rate).
    """

    def __init__(self, mode: FusionMode, variances: SensorVariances,
                 bias_time_constant_s: float) -> None:
        if mode is FusionMode.FILTER:
            raise ValueError("WeightedFusion takes the paper or variance mode")
        self._mode = mode
        self._variances = variances
        self._bias_tau = bias_time_constant_s
        self.gyro_bias_rad_s = 0.0

    def observe_imu(self, t: float, previous_t: float | None, gyro_rad_s: float | None,
                    absolute_yaw_rad: float | None, at_rest: bool) -> None:
        """Zero-velocity update: at rest the gyro reads its bias (first-order tracking)."""
        if (self._bias_tau > 0.0 and previous_t is not None and at_rest
                and gyro_rad_s is not None):
            weight = min(1.0, (t - previous_t) / self._bias_tau)
            self.gyro_bias_rad_s += weight * (float(gyro_rad_s) - self.gyro_bias_rad_s)

    def yaw(self, sources: YawSources) -> tuple[float, float]:
        """eq. (26), Prop. 4, over the yaw sources received so far."""
        return _fused_yaw(sources, self._variances, self._mode)

    def rate(self, sources: YawSources) -> tuple[float, float]:
        """eq. (27), Prop. 4, with the mode's weights."""
        return _fused_rate(sources, self._variances, self._mode)


class FilterFusion:
    """Mode ``filter``: the yaw from :class:`YawBiasFilter` (gyro and absolute yaw).

    The encoder yaw is left out of the yaw (its slip error never decays); the rate is
    eq (27) with inverse-variance weights over all three rates.

    Args:
        variances: the sources' variances (the absolute yaw's is the filter's measurement
            noise).
        yaw_process_std_rad_sqrt_s, bias_process_std_rad_s_sqrt_s: the filter's process
            noise of the yaw (gyro noise, rad/sqrt(s)) and of the bias (rad/s/sqrt(s)).
    """

    def __init__(self, variances: SensorVariances, yaw_process_std_rad_sqrt_s: float,
                 bias_process_std_rad_s_sqrt_s: float) -> None:
        self._variances = variances
        self._noise = (yaw_process_std_rad_sqrt_s, bias_process_std_rad_s_sqrt_s)
        YawBiasFilter(0.0, 1.0, *self._noise)  # validates the two stds
        self._filter: YawBiasFilter | None = None
        self.gyro_bias_rad_s = 0.0

    def observe_imu(self, t: float, previous_t: float | None, gyro_rad_s: float | None,
                    absolute_yaw_rad: float | None, at_rest: bool) -> None:
        """Predict with the gyro and correct with the absolute yaw; the first sample with an
        absolute yaw starts it."""
        if self._filter is None:
            if absolute_yaw_rad is None:
                return
            self._filter = YawBiasFilter(absolute_yaw_rad, self._variances.yaw_absolute_rad2,
                                         *self._noise)
        self._filter.update(t, gyro_rad_s, absolute_yaw_rad, self._variances.yaw_absolute_rad2)
        self.gyro_bias_rad_s = self._filter.bias_rad_s

    def yaw(self, sources: YawSources) -> tuple[float, float]:
        """The filtered yaw (eq 26 made recursive), wrapped, and its variance."""
        if self._filter is None:  # no IMU sample yet: weight what there is
            return _fused_yaw(sources, self._variances, FusionMode.VARIANCE)
        return wrap_angle(self._filter.yaw_rad), self._filter.yaw_var_rad2

    def rate(self, sources: YawSources) -> tuple[float, float]:
        """eq. (27), Prop. 4, with inverse-variance weights."""
        return _fused_rate(sources, self._variances, FusionMode.VARIANCE)


def make_fusion(mode: FusionMode, variances: SensorVariances, *,
                bias_time_constant_s: float = 0.0,
                yaw_process_std_rad_sqrt_s: float = 0.005,
                bias_process_std_rad_s_sqrt_s: float = 0.001) -> YawFusion:
    """The strategy of ``mode``; every argument is checked whichever mode uses it."""
    YawBiasFilter(0.0, 1.0, yaw_process_std_rad_sqrt_s, bias_process_std_rad_s_sqrt_s)
    if not (math.isfinite(bias_time_constant_s) and bias_time_constant_s >= 0.0):
        raise ValueError(f"gyro_bias_time_constant_s must be >= 0, got {bias_time_constant_s}")
    if mode is FusionMode.FILTER:
        return FilterFusion(variances, yaw_process_std_rad_sqrt_s,
                            bias_process_std_rad_s_sqrt_s)
    return WeightedFusion(mode, variances, bias_time_constant_s)
