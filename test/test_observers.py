"""Tests of the encoder and IMU observers (eqs 18-27) and the FusionObserver core."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from omni_humanoid_core.encoder_odometry import (
    encoder_body_twist,
    encoder_yaw,
    encoder_yaw_rate,
    pulses_to_angle,
    wheel_rates_from_pulses,
)
from omni_humanoid_core.kinematics import BaseKinematics, wrap_angle
from omni_humanoid_core.observer import FusionObserver, Sensor
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.roller_phase import RollerPhaseForward
from omni_humanoid_core.yaw_filter import YawBiasFilter
from omni_humanoid_core.yaw_fusion import (
    FusionMode,
    GyroYawIntegrator,
    SensorVariances,
    fuse_rate,
    fuse_yaw,
    fusion_weights,
)

RADIUS_M = 0.05
LENGTH_M = 0.25
ROLLER_RAD = math.radians(45.0)
ALPHAS_RAD = np.radians([45.0, 135.0, 225.0, 315.0])
BETAS_RAD = ALPHAS_RAD - math.pi / 2
R_EFF_M = RADIUS_M * math.sin(ROLLER_RAD)
# Physical model built here from the geometry: phi_dot_k = (beta_k . v - L wz) / r_eff
INVERSE = np.column_stack((np.cos(BETAS_RAD), np.sin(BETAS_RAD), -LENGTH_M * np.ones(4)))
INVERSE /= R_EFF_M
# its least-squares inverse: (vx, vy) = (r_eff / 2) K phi_dot, wz = -(r_eff / 4L) sum(phi_dot)
FORWARD = np.vstack(
    (
        R_EFF_M / 2 * np.vstack((np.cos(BETAS_RAD), np.sin(BETAS_RAD))),
        -R_EFF_M / (4 * LENGTH_M) * np.ones((1, 4)),
    )
)
VARIANCES = SensorVariances(
    yaw_encoder_rad2=1e-4,
    yaw_absolute_rad2=4e-4,
    yaw_gyro_rad2=1e-4,
    rate_encoder=1e-3,
    rate_absolute=1e-1,
    rate_gyro=1e-4,
)

speed = st.floats(-2.0, 2.0)


def test_local_model_is_consistent_and_matches_kinematics_module() -> None:
    assert_allclose(FORWARD @ INVERSE, np.eye(3), atol=1e-12)
    base = BaseKinematics.from_parameters(
        wheel_angles_rad=ALPHAS_RAD,
        wheel_radius_m=RADIUS_M,
        wheel_center_distance_m=LENGTH_M,
        roller_angle_rad=ROLLER_RAD,
    )
    assert_allclose(base.forward_matrix, FORWARD, atol=1e-12)


def test_pulses_to_angle() -> None:
    assert_allclose(pulses_to_angle(512, 1024), math.pi)
    assert_allclose(
        pulses_to_angle([0, 256, -1024, 2048], 1024), [0, math.pi / 2, -2 * math.pi, 4 * math.pi]
    )
    with pytest.raises(ValueError, match="pulses_per_rev"):
        pulses_to_angle(1, 0)
    with pytest.raises(ValueError, match="finite"):
        pulses_to_angle(math.nan, 1024)


def test_wheel_rate_from_constant_rate_pulses_within_quantisation() -> None:
    pulses_per_rev = 2048
    quantum_rad = 2 * math.pi / pulses_per_rev
    dt = 0.01
    rates = np.array([3.0, -7.5, 0.4, 12.0])  # rad/s
    times = np.arange(0.0, 2.0, dt)
    pulses = np.floor(np.outer(times, rates) / quantum_rad)  # the encoder counts whole pulses
    estimates = np.array(
        [wheel_rates_from_pulses(times[k - 2 : k + 1], pulses[k - 2 : k + 1], pulses_per_rev)
         for k in range(2, times.size)]
    )
    # each count is low by [0, 1) pulse, so (3 e2 - 4 e1 + e0) / (2 dt) < 2 pulses / dt
    assert np.max(np.abs(estimates - rates)) < 2 * quantum_rad / dt
    assert_allclose(estimates.mean(axis=0), rates, atol=0.05)


@settings(max_examples=50, deadline=None)
@given(vx=speed, vy=speed, wz=speed)
def test_prop3_round_trip_returns_the_twist(vx: float, vy: float, wz: float) -> None:
    twist = np.array([vx, vy, wz])
    wheel_rates = INVERSE @ twist
    assert_allclose(encoder_body_twist(FORWARD, wheel_rates), twist, atol=1e-12)
    assert_allclose(encoder_yaw_rate(FORWARD, wheel_rates), wz, atol=1e-12)


def test_encoder_yaw_after_pure_rotation() -> None:
    wz, duration = 0.7, 3.0
    phi = INVERSE @ np.array([0.0, 0.0, wz]) * duration  # every wheel turned the same way
    assert_allclose(encoder_yaw(FORWARD, phi), wz * duration, atol=1e-12)
    assert_allclose(encoder_yaw(FORWARD, phi), -R_EFF_M / (4 * LENGTH_M) * phi.sum())
    assert_allclose(encoder_yaw(FORWARD, phi, offset_rad=0.5), 0.5 + wz * duration)
    translation = INVERSE @ np.array([0.3, -0.2, 0.0]) * duration
    assert_allclose(encoder_yaw(FORWARD, translation), 0.0, atol=1e-12)


def test_encoder_functions_reject_bad_shapes() -> None:
    with pytest.raises(ValueError, match="forward_matrix"):
        encoder_body_twist(FORWARD[:2], np.zeros(4))
    with pytest.raises(ValueError, match="wheel_rates"):
        encoder_body_twist(FORWARD, np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        encoder_yaw(FORWARD, [0.0, math.nan, 0.0, 0.0])


def test_gyro_integration_of_a_constant_rate() -> None:
    gyro = GyroYawIntegrator(0.3)
    for t in [0.0, 0.1, 0.25, 0.3, 1.0, 2.0]:  # unequal steps
        yaw = gyro.update(t, 0.5)
    assert_allclose(yaw, 0.3 + 0.5 * 2.0)
    assert_allclose(gyro.yaw_rad, yaw)
    gyro.reset(-1.0)
    assert gyro.update(5.0, 0.5) == -1.0
    with pytest.raises(ValueError):
        gyro.update(5.0, 0.5)


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi),
     (-3 * math.pi / 2, math.pi / 2), (7.0, 7.0 - 2 * math.pi), (-7.0, 2 * math.pi - 7.0)],
)
def test_wrap_angle(angle: float, wrapped: float) -> None:
    result = wrap_angle(angle)
    assert isinstance(result, float)
    assert_allclose(result, wrapped, atol=1e-12)


def test_wrap_angle_arrays() -> None:
    result = wrap_angle(np.array([-math.pi, 4.0, -4.0]))
    assert_allclose(result, [math.pi, 4.0 - 2 * math.pi, 2 * math.pi - 4.0])


@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=20))
def test_wrap_angle_of_a_scalar_is_the_array_result_bit_for_bit(angles: list[float]) -> None:
    """A scalar takes a path without numpy (for the 250 Hz observer): the same numbers."""
    values = [*angles, -math.pi, math.pi, 3 * math.pi]
    scalars = [wrap_angle(a) for a in values]
    arrays = wrap_angle(np.array(values))
    assert arrays.tolist() == scalars


@pytest.mark.parametrize("mode", list(FusionMode))
def test_fusing_179_and_minus_179_degrees_gives_180(mode: FusionMode) -> None:
    yaw, _ = fuse_yaw(np.radians([179.0, -179.0]), [1.0, 1.0], mode=mode)
    assert_allclose(abs(math.degrees(yaw)), 180.0, atol=1e-9)


def test_paper_mode_is_the_equal_weight_mean_of_eq_26() -> None:
    yaw, variance = fuse_yaw([0.1, 0.2, 0.6], [1e-4, 4e-4, 1e-4], mode=FusionMode.PAPER)
    assert_allclose(yaw, 0.3)
    assert_allclose(variance, (1e-4 + 4e-4 + 1e-4) / 9)
    assert_allclose(fusion_weights([1.0, 5.0, 9.0], FusionMode.PAPER), [1 / 3] * 3)


def test_variance_weighting_pulls_towards_the_low_variance_sensor() -> None:
    # weights (1/1, 1/4) / 1.25 = (0.8, 0.2): 0.8 * 0.1 + 0.2 * 0.2 = 0.12
    yaw, variance = fuse_yaw([0.1, 0.2], [1.0, 4.0], mode=FusionMode.VARIANCE)
    assert_allclose(yaw, 0.12)
    assert_allclose(variance, 1 / (1 / 1.0 + 1 / 4.0))
    # the same pull across the wrap: 179 deg (weight 0.75) and -179 deg (weight 0.25)
    yaw, _ = fuse_yaw(np.radians([179.0, -179.0]), [1.0, 3.0], mode=FusionMode.VARIANCE)
    assert_allclose(math.degrees(yaw), 179.5)
    rate, rate_variance = fuse_rate([1.0, 2.0, 4.0], [1.0, 1.0, 2.0], mode=FusionMode.VARIANCE)
    assert_allclose(rate, (1.0 + 2.0 + 0.5 * 4.0) / 2.5)  # eq. (27) with weights 1/sigma^2
    assert_allclose(rate_variance, 1 / 2.5)


def test_rate_fusion_paper_mode_is_the_plain_mean() -> None:
    rate, variance = fuse_rate([0.3, 0.6, 0.9], [1.0, 1.0, 1.0], mode=FusionMode.PAPER)
    assert_allclose(rate, 0.6)
    assert_allclose(variance, 1 / 3)


def test_fusion_rejects_bad_inputs() -> None:
    with pytest.raises(ValueError, match="cancel"):
        fuse_yaw([0.0, math.pi], [1.0, 1.0], mode=FusionMode.PAPER)
    with pytest.raises(ValueError, match="positive"):
        fuse_yaw([0.0, 0.1], [1.0, 0.0], mode=FusionMode.VARIANCE)
    with pytest.raises(ValueError, match="shape"):
        fuse_rate([0.0, 0.1], [1.0], mode=FusionMode.PAPER)
    with pytest.raises(ValueError, match="finite"):
        fuse_rate([0.0, math.inf], [1.0, 1.0], mode=FusionMode.PAPER)
    with pytest.raises(ValueError, match="non-empty"):
        fusion_weights([], FusionMode.PAPER)
    with pytest.raises(ValueError, match="positive"):
        SensorVariances(1.0, 1.0, 1.0, 1.0, 1.0, -1.0)


# A synthetic route: at rest, translation, rotation in place (across +-pi), translation.
PHASES = [
    (0.5, (0.0, 0.0, 0.0)),
    (2.0, (0.4, 0.2, 0.0)),
    (1.5, (0.0, 0.0, 1.0)),
    (2.0, (0.5, 0.0, 0.0)),
]
START_POSE = (1.0, -0.5, 2.8)


def _truth(t: float) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Position (2,), yaw, wheel angles (4,) and body twist (3,) at time t."""
    position = np.array(START_POSE[:2])
    yaw = START_POSE[2]
    phi = np.zeros(4)
    start = 0.0
    for duration, twist_tuple in PHASES:
        twist = np.array(twist_tuple)
        tau = min(max(t - start, 0.0), duration)
        c, s = math.cos(yaw), math.sin(yaw)
        position = position + np.array([[c, -s], [s, c]]) @ twist[:2] * tau  # pure phases
        yaw += twist[2] * tau
        phi = phi + INVERSE @ twist * tau
        if t < start + duration:
            return position, yaw, phi, twist
        start += duration
    return position, yaw, phi, np.zeros(3)


def _run(
    observer: FusionObserver, origin: tuple[float, float], absolute_bias_rad: float = 0.0
) -> float:
    """Feed encoders at 100 Hz and the IMU at 200 Hz; return the max position error.

    ``origin`` is the true position the observer believes to be its start.
    """
    encoder_times = np.arange(0.0, 5.9, 0.01)
    imu_times = np.arange(0.0025, 5.9, 0.005)
    events = sorted([(t, "enc") for t in encoder_times] + [(t, "imu") for t in imu_times])
    worst = 0.0
    for t, kind in events:
        position, yaw, phi, twist = _truth(float(t))
        position += np.array(origin) - START_POSE[:2]
        if kind == "enc":
            accepted = observer.update_encoders(float(t), phi)
            estimate = observer.estimate()
            if accepted and estimate is not None:
                error = np.hypot(estimate.x - position[0], estimate.y - position[1])
                worst = max(worst, float(error))
        else:
            absolute = float(wrap_angle(yaw + absolute_bias_rad))
            assert observer.update_imu(float(t), twist[2], absolute, [0.0, 0.0])
    return worst


@pytest.mark.parametrize("mode", list(FusionMode))
def test_fusion_observer_tracks_a_synthetic_route(mode: FusionMode) -> None:
    observer = FusionObserver(FORWARD, VARIANCES, mode=mode)
    assert observer.estimate() is None
    assert not observer.update_encoders(-0.01, np.zeros(4))  # no initial yaw yet: ignored
    worst = _run(observer, origin=(0.0, 0.0))  # the route starts at the observer's origin
    estimate = observer.estimate()
    assert estimate is not None
    position, yaw, _, _ = _truth(estimate.t)
    position -= START_POSE[:2]
    # 1.3 mm seen: the backward derivative lags for one or two samples at each kink
    assert worst < 0.003  # m, over the whole route
    assert_allclose([estimate.x, estimate.y], position, atol=0.003)
    assert_allclose(wrap_angle(estimate.yaw - yaw), 0.0, atol=1e-4)
    c, s = math.cos(yaw), math.sin(yaw)
    assert_allclose([estimate.vx, estimate.vy], [0.5 * c, 0.5 * s], atol=1e-6)
    assert_allclose([estimate.vx_body, estimate.vy_body], [0.5, 0.0], atol=1e-6)
    assert_allclose([estimate.wz, estimate.ax, estimate.ay], 0.0, atol=1e-6)


def test_absolute_yaw_bias_enters_by_its_weight() -> None:
    bias = 0.03
    initial = (START_POSE[0], START_POSE[1], START_POSE[2])
    for mode, weight in [
        (FusionMode.PAPER, 1 / 3),
        (FusionMode.VARIANCE, (1 / 4e-4) / (1 / 1e-4 + 1 / 4e-4 + 1 / 1e-4)),
    ]:
        observer = FusionObserver(FORWARD, VARIANCES, mode=mode, initial_pose=initial)
        _run(observer, origin=initial[:2], absolute_bias_rad=bias)
        estimate = observer.estimate()
        assert estimate is not None
        _, yaw, _, _ = _truth(estimate.t)
        assert_allclose(wrap_angle(estimate.yaw - yaw), weight * bias, atol=2e-4)


def test_fusion_observer_rejects_bad_and_out_of_order_samples() -> None:
    observer = FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, 0.0))
    assert observer.update_encoders(1.0, np.zeros(4))
    assert observer.update_imu(1.0, 0.0, 0.0, [0.0, 0.0])
    before = observer.estimate()
    assert not observer.update_encoders(1.0, np.ones(4))  # same stamp
    assert not observer.update_encoders(0.5, np.ones(4))  # older stamp
    assert not observer.update_encoders(2.0, [0.0, math.nan, 0.0, 0.0])
    assert not observer.update_encoders(math.inf, np.ones(4))
    assert not observer.update_imu(0.9, 0.0, 0.0, [0.0, 0.0])
    assert not observer.update_imu(2.0, math.nan, 0.0, [0.0, 0.0])
    assert not observer.update_imu(2.0, 0.0, math.inf, [0.0, 0.0])
    assert not observer.update_imu(2.0, 0.0, 0.0, [0.0, math.nan])
    assert observer.estimate() == before
    with pytest.raises(ValueError, match="shape"):
        observer.update_encoders(3.0, np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        observer.update_imu(3.0, 0.0, 0.0, [0.0, 0.0, 0.0])


def test_stale_sensors() -> None:
    observer = FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, 0.0))
    assert observer.stale_sensors(0.0, 0.1) == {Sensor.ENCODERS, Sensor.IMU}
    observer.update_encoders(1.0, np.zeros(4))
    observer.update_imu(1.05, 0.0, 0.0, [0.0, 0.0])
    assert observer.stale_sensors(1.08, 0.1) == frozenset()
    assert observer.stale_sensors(1.12, 0.1) == {Sensor.ENCODERS}
    assert observer.stale_sensors(1.2, 0.1) == {Sensor.ENCODERS, Sensor.IMU}
    with pytest.raises(ValueError, match="timeout"):
        observer.stale_sensors(1.0, 0.0)


def test_initial_yaw_comes_from_the_first_absolute_yaw() -> None:
    observer = FusionObserver(FORWARD, VARIANCES)
    assert not observer.update_encoders(0.0, [1.0, 2.0, 3.0, 4.0])  # ignored: no yaw yet
    assert observer.update_imu(0.01, 0.0, -3.0, [0.0, 0.0])
    assert observer.update_encoders(0.02, [1.0, 2.0, 3.0, 4.0])  # encoder yaw offset to -3
    estimate = observer.estimate()
    assert estimate is not None
    assert_allclose([estimate.x, estimate.y, estimate.yaw], [0.0, 0.0, -3.0], atol=1e-12)
    assert_allclose(estimate.yaw_var, (1e-4 + 4e-4 + 1e-4) / 9)  # paper mode: sum(s^2) / 9


def test_accelerometer_is_rotated_into_odom() -> None:
    observer = FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, math.pi / 2))
    assert observer.update_imu(0.0, 0.0, math.pi / 2, [1.0, 0.0])
    estimate = observer.estimate()
    assert estimate is not None
    assert_allclose([estimate.ax, estimate.ay], [0.0, 1.0], atol=1e-12)
    assert estimate.wz == 0.0 and estimate.wz_var == pytest.approx(1e-4)  # gyro only


@pytest.mark.parametrize("tau", [0.0, 1.0])
def test_gyro_bias_zero_velocity_update(tau: float) -> None:
    # 10 s at rest with a 0.005 rad/s gyro bias: the raw integral (paper, Def. 3) drifts
    # by 0.05 rad; with the zero-velocity update the bias is learnt and the drift stops.
    bias = 0.005
    obs = FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, 0.0),
                         gyro_bias_time_constant_s=tau)
    dt = 0.004
    for k in range(2500):
        t = k * dt
        obs.update_encoders(t, np.zeros(4))
        obs.update_imu(t + dt / 2, bias, 0.0, np.zeros(2))
    gyro_yaw = obs.sources.gyro_yaw_rad  # the integrated-gyro source of eq. (26)
    assert gyro_yaw is not None
    if tau == 0.0:
        assert gyro_yaw == pytest.approx(bias * 10.0, rel=0.01)
        assert obs.gyro_bias_rad_s == 0.0
    else:
        assert obs.gyro_bias_rad_s == pytest.approx(bias, rel=1e-3)
        assert abs(gyro_yaw) < 0.1 * bias * 10.0  # under a tenth of the raw drift


def test_strided_encoder_rate_has_less_quantisation_noise() -> None:
    # 2048-pulse encoders at 250 Hz while the base drives at 0.2 m/s: the published
    # body speed's scatter drops with the stride (one pulse in 4 ms is 0.77 rad/s).
    twist = np.array([0.2, 0.0, 0.0])
    rates = np.linalg.pinv(FORWARD) @ twist
    scatter = {}
    for stride in (1, 5):
        obs = FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, 0.0),
                             encoder_rate_stride=stride)
        speeds = []
        for k in range(500):
            t = k * 0.004
            pulses = np.floor(rates * t * 2048 / (2 * math.pi))
            obs.update_encoders(t, pulses * 2 * math.pi / 2048)
            obs.update_imu(t + 0.002, 0.0, 0.0, np.zeros(2))
            estimate = obs.estimate()
            if k > 20 and estimate is not None:
                speeds.append(estimate.vx_body)
        scatter[stride] = float(np.std(speeds))
        assert float(np.mean(speeds)) == pytest.approx(0.2, abs=2e-3)
    assert scatter[5] < scatter[1] / 3.0
    with pytest.raises(ValueError, match="stride"):
        FusionObserver(FORWARD, VARIANCES, encoder_rate_stride=0)


def test_odometry_correction_applies_to_velocity_and_position() -> None:
    # A table saying -y travel really goes 2 % further and turns 1 deg, +y is exact.
    table = OdometryCorrection.from_table(np.radians([90.0, 270.0]), [1.0, 1.02],
                                          np.radians([0.0, 1.0]))
    observers = [FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, 0.0),
                                odometry_correction=c) for c in (None, table)]
    twist = np.array([0.0, -0.3, 0.0])  # body -y at 0.3 m/s, yaw 0
    for t in np.arange(0.0, 2.0001, 0.004):
        for observer in observers:
            observer.update_imu(float(t), 0.0, 0.0, [0.0, 0.0])
            observer.update_encoders(float(t), INVERSE @ twist * t)
    plain, corrected = (o.estimate() for o in observers)
    assert plain is not None and corrected is not None
    assert_allclose([plain.x, plain.y], [0.0, -0.6], atol=1e-9)
    turned = math.radians(1.0) - math.pi / 2  # -y turned 1 deg counter-clockwise
    assert_allclose([corrected.x, corrected.y],
                    0.612 * np.array([math.cos(turned), math.sin(turned)]), atol=1e-9)
    assert_allclose([corrected.vx_body, corrected.vy_body],
                    0.306 * np.array([math.cos(turned), math.sin(turned)]), atol=1e-9)


def test_the_roller_phase_map_gives_the_translation_before_the_table() -> None:
    # A 45-deg diagonal: wheels 0 and 2 turn slowly, wheels 1 and 3 fast. With
    # roller_phase the observer's velocity and position are the map's at the sample's
    # wheel angles, turned by the table; the yaw is the constant map's either way.
    from omni_humanoid_core.robot_config import load_robot_config

    base = load_robot_config().base
    constant = BaseKinematics.from_geometry(base)
    phase = RollerPhaseForward(base)
    table = OdometryCorrection.from_table(np.radians([0.0]), [1.0], np.radians([0.5]))
    rates = constant.inverse(np.array([0.2, 0.2, 0.0]))
    start = np.array([0.25, 0.0, -0.25, 0.0])  # the slow wheels on tilted rollers
    observers = [FusionObserver(constant.forward_matrix, VARIANCES,
                                initial_pose=(0.0, 0.0, 0.0), odometry_correction=table,
                                roller_phase=p) for p in (None, phase)]
    for t in np.arange(0.0, 1.0001, 0.004):
        for observer in observers:
            observer.update_imu(float(t), 0.0, 0.0, [0.0, 0.0])
            observer.update_encoders(float(t), start + rates * t)
    plain, phased = (o.estimate() for o in observers)
    assert plain is not None and phased is not None
    expected = table.apply(phase.forward(start + rates, rates)[:2])
    assert_allclose([phased.vx_body, phased.vy_body], expected, atol=1e-9)
    assert_allclose([plain.vx_body, plain.vy_body],
                    table.apply(constant.forward(rates)[:2]), atol=1e-9)
    # the slow wheels' tilted rollers read as more motion across the diagonal
    across = np.array([-1.0, 1.0]) / math.sqrt(2.0)
    assert abs((np.array([phased.x, phased.y]) - [plain.x, plain.y]) @ across) > 1e-4
    assert phased.yaw == pytest.approx(plain.yaw, abs=1e-12)


def test_the_odometry_lag_moves_the_position_back_by_lag_times_velocity() -> None:
    # robot.yaml's odometry_lag_s: the body trails its wheels by 9 ms of motion, so at
    # 0.3 m/s along (0.6, -0.8) the estimate sits 2.7 mm behind the odometry's position;
    # the velocity is the odometry's, and at rest the two positions agree.
    observers = [FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, 0.0),
                                odometry_lag_s=lag) for lag in (0.0, 0.009)]
    twist = np.array([0.18, -0.24, 0.0])
    for t in np.arange(0.0, 1.0001, 0.004):
        for observer in observers:
            observer.update_imu(float(t), 0.0, 0.0, [0.0, 0.0])
            observer.update_encoders(float(t), INVERSE @ twist * t)
    moving = [o.estimate() for o in observers]
    for t in np.arange(1.004, 1.5001, 0.004):  # stopped at the pose of t = 1 s
        for observer in observers:
            observer.update_imu(float(t), 0.0, 0.0, [0.0, 0.0])
            observer.update_encoders(float(t), INVERSE @ twist)
    resting = [o.estimate() for o in observers]
    assert all(e is not None for e in moving + resting)
    plain, lagged = moving
    assert plain is not None and lagged is not None
    assert_allclose([plain.x - lagged.x, plain.y - lagged.y], 0.009 * twist[:2], atol=1e-12)
    assert (lagged.vx_body, lagged.vy_body) == (plain.vx_body, plain.vy_body)
    assert observers[1].odometry_lag_s == 0.009
    rest_plain, rest_lagged = resting
    assert rest_plain is not None and rest_lagged is not None
    assert_allclose([rest_lagged.x, rest_lagged.y], [rest_plain.x, rest_plain.y], atol=1e-12)
    with pytest.raises(ValueError, match="odometry_lag_s"):
        FusionObserver(FORWARD, VARIANCES, odometry_lag_s=-0.001)


def test_missed_pulses_are_compensated_by_their_probability() -> None:
    # Encoders that miss 1 % of the pulses report 0.99 of each wheel's angle: told so,
    # the observer divides it back out; told nothing, it falls 1 % short.
    observers = [FusionObserver(FORWARD, VARIANCES, initial_pose=(0.0, 0.0, 0.0),
                                missed_pulse_probability=p) for p in (0.0, 0.01)]
    twist = np.array([0.3, 0.1, 0.0])
    for t in np.arange(0.0, 2.0001, 0.004):
        for observer in observers:
            observer.update_imu(float(t), 0.0, 0.0, [0.0, 0.0])
            observer.update_encoders(float(t), 0.99 * INVERSE @ twist * t)
    plain, compensated = (o.estimate() for o in observers)
    assert plain is not None and compensated is not None
    assert_allclose([plain.x, plain.y], 0.99 * 2.0 * twist[:2], atol=1e-9)
    assert_allclose([compensated.x, compensated.y], 2.0 * twist[:2], atol=1e-9)
    assert_allclose([compensated.vx_body, compensated.vy_body], twist[:2], atol=1e-9)
    with pytest.raises(ValueError, match="missed_pulse_probability"):
        FusionObserver(FORWARD, VARIANCES, missed_pulse_probability=1.0)


#: fusion_observer's default stds (config/observer.yaml), squared
NODE_VARIANCES = SensorVariances(0.05**2, 0.01**2, 0.05**2, 0.02**2, 0.5**2, 0.01**2)


def _yaw_errors(mode: FusionMode, seed: int) -> np.ndarray:
    """Yaw error (rad) after 2 s of a 20 s weave, gyro bias 0.005 rad/s, default noise."""
    rng = np.random.default_rng(seed)
    observer = FusionObserver(FORWARD, NODE_VARIANCES, mode=mode,
                              initial_pose=(0.0, 0.0, 0.0), gyro_bias_time_constant_s=1.0)
    errors = []
    for t in np.arange(0.0, 20.0, 0.004):
        yaw = 0.6 - 0.6 * math.cos(0.5 * t)
        rate = 0.3 * math.sin(0.5 * t)
        assert observer.update_imu(float(t), rate + 0.005 + rng.normal(0.0, 0.01),
                                   yaw + rng.normal(0.0, 0.01), [0.0, 0.0])
        observer.update_encoders(float(t), INVERSE @ np.array([0.2 * t, 0.0, yaw]))
        estimate = observer.estimate()
        assert estimate is not None
        if t > 2.0:
            errors.append(wrap_angle(estimate.yaw - yaw))
    return np.array(errors)


@pytest.mark.parametrize("seed", [1, 2])
def test_filter_mode_averages_the_compass_noise_and_ignores_the_gyro_bias(seed: int) -> None:
    filtered, weighted = _yaw_errors(FusionMode.FILTER, seed), _yaw_errors(FusionMode.VARIANCE,
                                                                          seed)
    rms = [float(np.sqrt(np.mean(e**2))) for e in (filtered, weighted)]
    # measured: filter mean -0.1 and 0.4 mrad, RMS 1.3 mrad; variance mean 2 mrad, RMS 9.5
    assert abs(float(filtered.mean())) < 0.001
    assert rms[0] < 0.002
    assert rms[0] < rms[1] / 4.0


def test_filter_mode_follows_a_turn_across_pi() -> None:
    observer = FusionObserver(FORWARD, VARIANCES, mode=FusionMode.FILTER,
                              initial_pose=(0.0, 0.0, 3.0))
    for t in np.arange(0.0, 1.0001, 0.004):
        yaw = 3.0 + 0.5 * t  # passes +pi at t = 0.28 s
        assert observer.update_imu(float(t), 0.5, float(wrap_angle(yaw)), [0.0, 0.0])
    estimate = observer.estimate()
    assert estimate is not None
    assert wrap_angle(estimate.yaw - 3.5) == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < estimate.yaw_var < VARIANCES.yaw_absolute_rad2
    with pytest.raises(ValueError, match="yaw_process_std"):
        FusionObserver(FORWARD, VARIANCES, yaw_process_std_rad_sqrt_s=0.0)


def test_yaw_bias_filter_learns_the_gyro_bias_while_turning() -> None:
    rng = np.random.default_rng(3)
    kf = YawBiasFilter(0.0, 1e-4, 0.005, 0.001)
    for t in np.arange(0.0, 20.0, 0.004):
        yaw = 0.8 * math.sin(0.4 * t)
        kf.update(float(t), 0.32 * math.cos(0.4 * t) + 0.005 + rng.normal(0.0, 0.01),
                  yaw + rng.normal(0.0, 0.01), 1e-4)
    assert kf.bias_rad_s == pytest.approx(0.005, abs=0.0015)
    assert wrap_angle(kf.yaw_rad - 0.8 * math.sin(0.4 * 20.0)) == pytest.approx(0.0, abs=0.004)
    assert 0.0 < kf.yaw_var_rad2 < 1e-5  # far below the compass's 1e-4
    with pytest.raises(ValueError, match="bias_process_std"):
        YawBiasFilter(0.0, 1e-4, 0.005, 0.0)
