"""The observer of the base: encoders and IMU fused into pose, twist and acceleration.

Paper Section 4, eqs 18-27, composed from :mod:`~omni_humanoid_core.encoder_odometry`
(eqs 18-25) and :mod:`~omni_humanoid_core.yaw_fusion` (Prop. 4 and Def. 3).
Pure numpy; every update takes its timestamp explicitly and never reads a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
import numpy.typing as npt

from omni_humanoid_core.checks import all_finite
from omni_humanoid_core.encoder_odometry import EncoderOdometry
from omni_humanoid_core.kinematics import rotation, wrap_angle
from omni_humanoid_core.numerics import BackwardDerivative
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.roller_phase import RollerPhaseForward
from omni_humanoid_core.sensor_checks import EncoderPlausibility, ImuFields, Verdict
from omni_humanoid_core.yaw_fusion import (
    FusionMode,
    GyroYawIntegrator,
    SensorVariances,
    YawSources,
    make_fusion,
)


class Sensor(Enum):
    """The observer's input streams, as reported by ``FusionObserver.stale_sensors``."""

    ENCODERS = "encoders"
    IMU = "imu"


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


class FusionObserver:
    """Online observer fusing wheel encoders and an IMU (eqs 18-27).

    Each source is held at its latest sample between updates (zero-order hold):

    - encoders (:meth:`update_encoders`): wheel angles give the encoder yaw (eq 23) and,
      through the backward derivative (eq 19), the body twist (Prop. 3) and its yaw
      rate (eq 24);
    - IMU (:meth:`update_imu`): the gyro rate, integrated to a yaw (Def. 3, eq 25); the
      absolute yaw (the paper's "inclinometer", docs/equations.md erratum 11: compass-like,
      in the ``odom`` frame) and its backward derivative; the body acceleration.

    Yaw and yaw rate are fused over the sources received so far (Prop. 4). The position
    is the trapezoid integral (eq 25) of the body velocity rotated into ``odom`` by the
    fused yaw, updated at each encoder sample; the first interval uses the two-point
    velocity, which gives that interval's encoder displacement exactly.

    Initialisation: the initial yaw is ``initial_pose``'s, or else the first absolute-yaw
    sample's; encoder samples before it are ignored. The encoder yaw gets an offset so
    that it starts at the initial yaw, and the gyro yaw starts there.

    Rejection: a sample with a non-finite field, or a stamp not later than the previous
    sample of the same sensor, is rejected, and so is an encoder sample whose implied
    wheel speed exceeds ``max_wheel_rate_rad_s``; the update returns a false
    :class:`~omni_humanoid_core.sensor_checks.Verdict` naming the reason and the
    state is unchanged. When the encoder samples after such a jump continue from it (a
    counter reset), the odometry is re-baselined (``sensor_checks.EncoderPlausibility``).
    An IMU field the caller marks unusable (``ImuFields``, from the message's
    covariances) is ignored and the rest of the sample used. A wrong array shape is a
    programming error and raises ValueError.

    Not modelled: the variance of position and velocity, and the growth of the
    encoder and gyro yaw variances with distance and time (they are constants).

    Args:
        forward_matrix: (3, 4) F with body twist ``(vx, vy, wz) = F @ phi_dot``.
        variances: the sources' variances (used for weights in VARIANCE mode).
        mode: the fusion mode (:mod:`omni_humanoid_core.yaw_fusion`).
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
            the yaw filter's process noise of the yaw (gyro noise, rad/sqrt(s))
            and of the gyro bias (its random walk, rad/s/sqrt(s)).
        max_wheel_rate_rad_s: the fastest plausible wheel speed (rad/s; the motor limit
            with a margin); None checks no wheel speed.
        odometry_lag_s: the body trails the position the wheels report by this much
            motion (robot.yaml ``odometry_lag_s``): the estimate is the odometry's
            position minus this times the velocity.
        missed_pulse_probability: the share of pulses the encoders miss: the wheel
            angles are divided by ``1 - p``, the share of the motion they count on
            average (0: taken as they are).
        roller_phase: the body translation from this map of the roller each wheel
            stands on (:class:`RollerPhaseForward`), before ``odometry_correction``;
            None: from ``forward_matrix``.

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
        max_wheel_rate_rad_s: float | None = None,
        odometry_lag_s: float = 0.0,
        missed_pulse_probability: float = 0.0,
        roller_phase: RollerPhaseForward | None = None,
    ) -> None:
        self._fusion = make_fusion(
            mode, variances, bias_time_constant_s=gyro_bias_time_constant_s,
            yaw_process_std_rad_sqrt_s=yaw_process_std_rad_sqrt_s,
            bias_process_std_rad_s_sqrt_s=bias_process_std_rad_s_sqrt_s)
        start = (0.0, 0.0) if initial_pose is None else initial_pose[:2]
        self._odometry = EncoderOdometry(forward_matrix, start, rate_stride=encoder_rate_stride,
                                         correction=odometry_correction,
                                         roller_phase=roller_phase)
        if not (math.isfinite(odometry_lag_s) and odometry_lag_s >= 0.0):
            raise ValueError(f"odometry_lag_s must be >= 0, got {odometry_lag_s}")
        self._odometry_lag_s = odometry_lag_s
        if not 0.0 <= missed_pulse_probability < 1.0:
            raise ValueError("missed_pulse_probability must be in [0, 1), got "
                             f"{missed_pulse_probability}")
        self._pulse_share = 1.0 - missed_pulse_probability
        self._yaw0 = None if initial_pose is None else float(initial_pose[2])
        if self._yaw0 is not None and not math.isfinite(self._yaw0):
            raise ValueError(f"initial yaw must be finite, got {self._yaw0}")
        self._gyro = GyroYawIntegrator(0.0 if self._yaw0 is None else self._yaw0)
        self._absolute_rate = BackwardDerivative()
        self._sources = YawSources()
        self._stamps: dict[Sensor, float] = {}
        self._accel_body = np.zeros(2)
        self._plausibility = (None if max_wheel_rate_rad_s is None
                              else EncoderPlausibility(max_wheel_rate_rad_s))

    @property
    def sources(self) -> YawSources:
        """The latest yaw and yaw rate of each source (read them; do not change them)."""
        return self._sources

    @property
    def odometry_lag_s(self) -> float:
        """The lag subtracted from the odometry's position (s of motion)."""
        return self._odometry_lag_s

    @property
    def gyro_bias_rad_s(self) -> float:
        """The gyro bias the fusion subtracts, rad/s."""
        return self._fusion.gyro_bias_rad_s

    def _check(self, sensor: Sensor, t: float, *fields: npt.ArrayLike) -> Verdict:
        if not all_finite(t, *fields):
            return Verdict.NON_FINITE
        if sensor in self._stamps and t <= self._stamps[sensor]:
            return Verdict.OUT_OF_ORDER
        return Verdict.ACCEPTED

    def update_encoders(self, t: float, wheel_angles: npt.ArrayLike) -> Verdict:
        """Add a wheel-angle sample.

        Args:
            t: sample time in s.
            wheel_angles: (4,) phi in rad, in the forward matrix's wheel order.

        Returns:
            The verdict: true if used; false if rejected (class docstring) or waiting
            for the initial yaw.

        Raises:
            ValueError: if ``wheel_angles`` does not have shape (4,).
        """
        phi = np.asarray(wheel_angles, dtype=np.float64)
        if phi.shape != (4,):
            raise ValueError(f"wheel_angles must have shape (4,), got {phi.shape}")
        if self._pulse_share != 1.0:
            # eq. (18) counts each pulse with probability 1 - p: on average the angle
            # is (1 - p) times the wheel's (not in the paper: a known sensor fault rate)
            phi = phi / self._pulse_share
        if self._yaw0 is None:
            return Verdict.WAITING
        verdict = self._check(Sensor.ENCODERS, t, phi)
        if verdict is Verdict.ACCEPTED and self._plausibility is not None:
            verdict, checked = self._plausibility.check(t, phi)
            if checked is None:
                return verdict
            phi = checked
        if not verdict:
            return verdict
        self._stamps[Sensor.ENCODERS] = t
        odometry = self._odometry

        def heading() -> float:
            self._sources.encoder_yaw_rad = odometry.yaw_rad
            self._sources.encoder_rate_rad_s = odometry.rate_rad_s
            return self._fusion.yaw(self._sources)[0]

        odometry.update(t, phi, self._yaw0, heading)
        self._sources.encoder_yaw_rad = odometry.yaw_rad
        self._sources.encoder_rate_rad_s = odometry.rate_rad_s
        return verdict

    @property
    def encoder_resets(self) -> int:
        """Encoder counter resets re-baselined so far."""
        return 0 if self._plausibility is None else self._plausibility.resets

    def update_imu(
        self, t: float, gyro_z_rad_s: float, absolute_yaw_rad: float, accel_body: npt.ArrayLike,
        fields: ImuFields | None = None,
    ) -> Verdict:
        """Add an IMU sample.

        Args:
            t: sample time in s.
            gyro_z_rad_s: gyro yaw rate in rad/s.
            absolute_yaw_rad: absolute yaw in ``odom`` (the paper's theta_l, erratum 11),
                rad, wrapped or not.
            accel_body: (2,) accelerometer (ax, ay) in ``base_link``, m/s^2.
            fields: which of the three may be used (default: all); the values of an
                unusable field are ignored, also when they are not finite.

        Returns:
            The verdict: true if used (``FIELD_IGNORED`` when a field was left out);
            false if rejected (class docstring).

        Raises:
            ValueError: if ``accel_body`` does not have shape (2,).
        """
        accel = np.asarray(accel_body, dtype=np.float64)
        if accel.shape != (2,):
            raise ValueError(f"accel_body must have shape (2,), got {accel.shape}")
        use = fields or ImuFields(True, True, True)
        used = [value for value, ok in ((gyro_z_rad_s, use.angular_velocity),
                                        (absolute_yaw_rad, use.orientation),
                                        (accel, use.linear_acceleration)) if ok]
        verdict = self._check(Sensor.IMU, t, *used)
        if not verdict:
            return verdict
        previous_t = self._stamps.get(Sensor.IMU)
        self._stamps[Sensor.IMU] = t
        absolute = self._take_absolute_yaw(t, float(absolute_yaw_rad)) if use.orientation else None
        gyro = float(gyro_z_rad_s) if use.angular_velocity else None
        at_rest = self._odometry.at_rest(self.REST_SPEED_M_S, self.REST_RATE_RAD_S)
        self._fusion.observe_imu(t, previous_t, gyro, absolute, at_rest)
        if gyro is not None:
            corrected = gyro - self._fusion.gyro_bias_rad_s
            self._sources.gyro_yaw_rad = self._gyro.update(t, corrected)  # Def. 3, eq. (25)
            self._sources.gyro_rate_rad_s = corrected
        if use.linear_acceleration:
            self._accel_body = accel
        return Verdict.ACCEPTED if use.complete else Verdict.FIELD_IGNORED

    def _take_absolute_yaw(self, t: float, absolute_yaw_rad: float) -> float:
        """The absolute yaw source and its rate; returns the unwrapped absolute yaw."""
        if self._yaw0 is None:
            self._yaw0 = absolute_yaw_rad
            self._gyro.reset(self._yaw0)
        sources = self._sources
        if sources.absolute_yaw_rad is None:
            sources.absolute_yaw_rad = absolute_yaw_rad
        else:  # unwrap, so that its derivative does not jump at +-pi
            sources.absolute_yaw_rad += wrap_angle(absolute_yaw_rad - sources.absolute_yaw_rad)
        rate = self._absolute_rate.update(t, sources.absolute_yaw_rad)  # d(theta_l)/dt, eq (27)
        sources.absolute_rate_rad_s = None if rate is None else float(rate)
        return sources.absolute_yaw_rad

    def estimate(self) -> Estimate | None:
        """The current fused estimate, or None before the first accepted sample.

        Velocities are zero until two encoder samples, and the acceleration until the
        first IMU sample.
        """
        if not self._stamps:
            return None
        t = max(self._stamps.values())
        yaw, yaw_var = self._fusion.yaw(self._sources)
        wz, wz_var = self._fusion.rate(self._sources)
        to_world = rotation(yaw)
        v_body = self._odometry.body_velocity
        v_world = to_world @ v_body
        a_world = to_world @ self._accel_body
        # constant velocity from the newest encoder sample to t (zero-order hold), less the
        # distance the body trails the wheels by (the tread's lag; not in the paper)
        hold_s = t - self._stamps.get(Sensor.ENCODERS, t) - self._odometry_lag_s
        x, y = self._odometry.position + v_world * hold_s
        return Estimate(
            t=t,
            x=float(x),
            y=float(y),
            yaw=yaw,
            vx=float(v_world[0]),
            vy=float(v_world[1]),
            wz=wz,
            vx_body=float(v_body[0]),
            vy_body=float(v_body[1]),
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
