"""Encoder and IMU models (pure numpy), and the sensor defaults of config/sensors.yaml."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_core.param_schema import ParamSpec
from omni_humanoid_sim.config import EncodersConfig, ImuConfig
from omni_humanoid_sim.sensor_models import (
    EncoderModel,
    EncoderNoise,
    ImuModel,
    ImuNoise,
    SampleDecimator,
    make_rng,
    rotation_from_quaternion,
)

SENSORS_YAML = Path(__file__).resolve().parents[1] / "config" / "sensors.yaml"
R = 2048


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-500.0, 500.0), min_size=1, max_size=30))
def test_noise_free_encoder_within_one_pulse(path: list[float]) -> None:
    """eq 18 with no faults: 0 <= true - measured < 2 pi / R along any path of angles."""
    model = EncoderModel(R, 1)
    for angle in path:
        measured = model.measure([angle])
        assert measured is not None
        error = angle - measured[0]
        assert -1e-9 <= error < 2 * math.pi / R + 1e-9


def test_encoder_is_the_pulse_count() -> None:
    model = EncoderModel(4, 2)
    measured = model.measure([math.pi / 2 + 0.01, -0.01])
    assert measured is not None
    assert_allclose(measured, [math.pi / 2, -math.pi / 2])  # eta = 1 and -1 at R = 4


def test_missed_pulses_lose_the_configured_fraction() -> None:
    p = 0.05
    model = EncoderModel(R, 4, EncoderNoise(missed_pulse_probability=p), make_rng(3, 1))
    angles = np.zeros(4)
    for _ in range(2000):
        angles += np.array([0.02, -0.02, 0.05, 0.0])
        measured = model.measure(angles)
    assert measured is not None
    assert_allclose(measured[:3] / angles[:3], 1.0 - p, rtol=0.01)
    assert measured[3] == 0.0


def test_dropout_rate() -> None:
    model = EncoderModel(R, 4, EncoderNoise(dropout_probability=0.1), make_rng(5, 1))
    dropped = sum(model.measure(np.full(4, 0.001 * k)) is None for k in range(20000))
    assert dropped / 20000 == pytest.approx(0.1, rel=0.1)


def test_encoder_faults_are_seeded() -> None:
    def run(seed: int) -> list[float]:
        noise = EncoderNoise(missed_pulse_probability=0.2, dropout_probability=0.2)
        model = EncoderModel(R, 1, noise, make_rng(seed, 1))
        return [float(m[0]) if (m := model.measure([0.1 * k])) is not None else -1.0
                for k in range(200)]

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_encoder_rejects_bad_input() -> None:
    model = EncoderModel(R, 2)
    with pytest.raises(ValueError):
        model.measure([0.0, math.nan])
    with pytest.raises(ValueError):
        EncoderNoise(dropout_probability=1.0)


def _level(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def test_gyro_noise_std_and_bias() -> None:
    """Measured gyro noise std within 15 % of configured (large seeded sample)."""
    noise = ImuNoise(gyro_bias_rad_s=0.005, gyro_noise_std_rad_s=0.01)
    model = ImuModel(noise, make_rng(0, 2))
    rates = []
    for k in range(20001):
        sample = model.measure(0.004 * k, _level(0.3), (0.0, 0.0, 0.0), (0.0, 0.0, 0.2))
        if sample is not None:
            rates.append(sample.angular_velocity_rad_s)
    z = np.array(rates)[:, 2]
    assert np.std(z) == pytest.approx(0.01, rel=0.15)
    assert np.mean(z) == pytest.approx(0.2 + 0.005, abs=0.001)
    assert np.std(np.array(rates)[:, 0]) == pytest.approx(0.01, rel=0.15)


def test_yaw_and_accel_noise_std() -> None:
    model = ImuModel(ImuNoise(accel_noise_std_m_s2=0.05, yaw_noise_std_rad=0.01),
                     make_rng(1, 2))
    samples = [model.measure(0.004 * k, _level(1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
               for k in range(20001)]
    yaw = np.array([s.yaw_rad for s in samples if s is not None])
    accel = np.array([s.linear_acceleration_m_s2 for s in samples if s is not None])
    assert np.std(yaw) == pytest.approx(0.01, rel=0.15)
    assert np.mean(yaw) == pytest.approx(1.0, abs=0.001)
    assert np.std(accel[:, 0]) == pytest.approx(0.05, rel=0.15)


def test_accelerometer_at_rest_reads_plus_g() -> None:
    model = ImuModel()
    first = model.measure(0.0, _level(0.7), (0, 0, 0), (0, 0, 0))  # no difference yet: g only
    assert first is not None
    assert_allclose(first.linear_acceleration_m_s2, [0.0, 0.0, 9.81], atol=1e-12)
    assert model.measure(0.0, _level(0.7), (0, 0, 0), (0, 0, 0)) is None  # time must advance
    sample = model.measure(0.004, _level(0.7), (0, 0, 0), (0, 0, 0))
    assert sample is not None
    assert_allclose(sample.linear_acceleration_m_s2, [0.0, 0.0, 9.81], atol=1e-12)
    assert_allclose(sample.angular_velocity_rad_s, 0.0)
    assert sample.yaw_rad == pytest.approx(0.7)


def test_accelerometer_is_body_frame_mean_acceleration() -> None:
    """World acceleration (1, 2) m/s^2 seen by a robot at yaw 90 deg: body (2, -1)."""
    yaw = math.pi / 2
    world_from_body = rotation_from_quaternion(_level(yaw))
    model = ImuModel()
    dt = 0.004
    for k in range(3):
        v_world = np.array([1.0, 2.0, 0.0]) * k * dt
        sample = model.measure(k * dt, _level(yaw), world_from_body.T @ v_world, (0, 0, 0))
    assert sample is not None
    assert_allclose(sample.linear_acceleration_m_s2, [2.0, -1.0, 9.81], atol=1e-9)


def test_orientation_quaternion_carries_the_yaw() -> None:
    model = ImuModel()
    model.measure(0.0, _level(-3.0), (0, 0, 0), (0, 0, 0))
    sample = model.measure(0.01, _level(-3.0), (0, 0, 0), (0, 0, 0))
    assert sample is not None
    x, y, z, w = sample.orientation_xyzw
    assert x == 0.0 and y == 0.0
    assert math.atan2(2 * w * z, 1 - 2 * z * z) == pytest.approx(-3.0)
    assert wrap_angle(2 * math.pi + 0.5) == pytest.approx(0.5)


def test_imu_noise_is_seeded() -> None:
    def run(seed: int) -> list[float]:
        model = ImuModel(ImuNoise(gyro_noise_std_rad_s=0.1), make_rng(seed, 2))
        out = [model.measure(0.01 * k, _level(0.0), (0, 0, 0), (0, 0, 0)) for k in range(50)]
        return [float(s.angular_velocity_rad_s[2]) for s in out if s is not None]

    assert run(4) == run(4) and run(4) != run(5)


@pytest.mark.parametrize(("rate_in", "rate_out"), [(250.0, 100.0), (250.0, 250.0),
                                                  (100.0, 250.0), (500.0, 125.0)])
def test_decimator_mean_rate(rate_in: float, rate_out: float) -> None:
    decimator = SampleDecimator(rate_out)
    stamps = [k / rate_in for k in range(int(10 * rate_in))]
    kept = [t for t in stamps if decimator.due(t)]
    achieved = (len(kept) - 1) / (kept[-1] - kept[0])
    assert achieved == pytest.approx(min(rate_in, rate_out), rel=0.02)


def test_decimator_restarts_when_time_goes_back() -> None:
    decimator = SampleDecimator(10.0)
    assert decimator.due(5.0) and not decimator.due(5.01)
    assert decimator.due(0.0)


@pytest.mark.parametrize(("node", "specs"), [("encoders", EncodersConfig.specs()),
                                             ("imu", ImuConfig.specs())])
def test_node_defaults_are_the_default_sensor_noise(
    node: str, specs: Sequence[ParamSpec]
) -> None:
    """config/sensors.yaml and the nodes' built-in defaults never drift apart."""
    yaml_params = yaml.safe_load(SENSORS_YAML.read_text())[node]["ros__parameters"]
    defaults = {s.name: s.default for s in specs}
    for key, value in yaml_params.items():
        assert defaults[key] == (tuple(value) if isinstance(value, list) else value), key
