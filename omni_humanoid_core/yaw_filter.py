"""The ``filter`` fusion mode's yaw: eq (26) made recursive, a two-state Kalman filter."""

from __future__ import annotations

import math

import numpy as np

from omni_humanoid_core.kinematics import wrap_angle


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

    def update(self, t: float, gyro_rad_s: float | None, absolute_yaw_rad: float | None,
               absolute_var_rad2: float) -> float:
        """Predict to ``t`` with the gyro, correct with the absolute yaw; return the yaw.

        The first call has no interval to predict over: it only corrects. A sample
        without a usable gyro rate (None) predicts with the last one held; one without a
        usable absolute yaw (None) only predicts.
        """
        if self._last is not None:
            t0, gyro0 = self._last
            gyro = gyro0 if gyro_rad_s is None else gyro_rad_s
            dt = t - t0
            # Def. 3, eq (25): trapezoid of the bias-corrected rate over the interval
            self._x[0] += dt * (0.5 * (gyro0 + gyro) - self._x[1])
            f = np.array([[1.0, -dt], [0.0, 1.0]])
            self._p = f @ self._p @ f.T + np.diag(self._q * dt)
            self._last = (t, gyro)
        elif gyro_rad_s is not None:
            self._last = (t, gyro_rad_s)
        if absolute_yaw_rad is not None:
            # eq (26) for the prediction and the absolute yaw by inverse variance (Kalman
            # gain)
            innovation = wrap_angle(absolute_yaw_rad - self._x[0])
            gain = self._p[:, 0] / (self._p[0, 0] + absolute_var_rad2)
            self._x += gain * innovation
            self._p -= np.outer(gain, self._p[0, :])
        return float(self._x[0])
