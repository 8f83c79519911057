"""Sensor plausibility (core.sensor_checks) and the observer's use of it: one bad sample
must not move the estimate; a counter reset re-baselines the odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_humanoid_core.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_core.observer import FusionObserver
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_core.sensor_checks import (
    EncoderPlausibility,
    ImuFields,
    Verdict,
    imu_fields,
)
from omni_humanoid_core.yaw_fusion import FusionMode, SensorVariances

ROBOT = load_robot_config()
FORWARD = BaseKinematics.from_geometry(ROBOT.base, KinematicsMode.PHYSICAL).forward_matrix
INVERSE = BaseKinematics.from_geometry(ROBOT.base, KinematicsMode.PHYSICAL).inverse_matrix
MAX_RATE = 1.5 * ROBOT.base.max_wheel_speed_rad_s
VARIANCES = SensorVariances(0.05**2, 0.01**2, 0.05**2, 0.02**2, 0.5**2, 0.01**2)
DT = 0.004  # the sensors' 250 Hz
GOOD_COV = [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4]


def test_plausible_samples_pass_unchanged() -> None:
    check = EncoderPlausibility(MAX_RATE)
    phi = np.array([1.0, -2.0, 3.0, -4.0])
    for k in range(50):  # 40 rad/s on one wheel: above the motor limit, within the margin
        sample = phi + np.array([40.0, -10.0, 0.0, 5.0]) * k * DT
        verdict, angles = check.check(k * DT, sample)
        assert verdict is Verdict.ACCEPTED
        assert angles is not None and np.array_equal(angles, sample)
    assert check.resets == 0


def test_a_single_glitch_is_rejected_and_the_stream_goes_on() -> None:
    check = EncoderPlausibility(MAX_RATE)
    rate = np.array([10.0, -10.0, 10.0, -10.0])
    for k in range(10):
        assert check.check(k * DT, 20.0 + rate * k * DT)[0] is Verdict.ACCEPTED
    verdict, angles = check.check(10 * DT, np.zeros(4))  # one zeroed sample
    assert verdict is Verdict.IMPLAUSIBLE_JUMP and angles is None
    verdict, angles = check.check(11 * DT, 20.0 + rate * 11 * DT)  # back to normal
    assert verdict is Verdict.ACCEPTED
    assert angles is not None and np.allclose(angles, 20.0 + rate * 11 * DT)
    assert check.resets == 0


def test_a_reset_continues_from_the_last_angles_at_the_last_rate() -> None:
    check = EncoderPlausibility(MAX_RATE)
    rate = np.array([12.0, -8.0, 12.0, -8.0])
    for k in range(10):
        check.check(k * DT, 30.0 + rate * k * DT)
    assert check.check(10 * DT, rate * 0.0)[0] is Verdict.IMPLAUSIBLE_JUMP  # counters reset
    outputs = []
    for k in range(11, 20):  # the reset stream goes on at the same rate
        verdict, angles = check.check(k * DT, rate * (k - 10) * DT)
        assert angles is not None
        outputs.append(angles)
        assert verdict is (Verdict.REBASELINED if k == 11 else Verdict.ACCEPTED)
    # Continuous with the angles before the reset: exactly the uninterrupted stream.
    expected = [30.0 + rate * k * DT for k in range(11, 20)]
    assert np.allclose(outputs, expected, atol=1e-12)
    assert check.resets == 1


@settings(max_examples=200, deadline=None)
@given(jump=st.floats(-200.0, 200.0).filter(lambda j: abs(j) > MAX_RATE * DT * 1.01),
       wheel=st.integers(0, 3))
def test_any_jump_beyond_the_motor_limit_is_rejected(jump: float, wheel: int) -> None:
    check = EncoderPlausibility(MAX_RATE)
    check.check(0.0, np.zeros(4))
    sample = np.zeros(4)
    sample[wheel] = jump
    assert check.check(DT, sample)[0] is Verdict.IMPLAUSIBLE_JUMP


def test_bad_limit_is_refused() -> None:
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="max_rate_rad_s"):
            EncoderPlausibility(bad)


@pytest.mark.parametrize(("covariance", "usable"), [
    (GOOD_COV, True),
    ([0.0] * 9, True),  # "known exactly" (variance 0) is allowed
    ([-1.0] + [0.0] * 8, False),  # -1: the field is not provided
    ([1e-4, 0, 0, 0, -1e-4, 0, 0, 0, 1e-4], False),  # a negative variance
    ([1e-4, 0, 0, 0, math.nan, 0, 0, 0, 1e-4], False),
    ([1e-4] * 8, False),  # not 3x3
])
def test_imu_field_usable_from_its_covariance(covariance: list[float], usable: bool) -> None:
    fields = imu_fields(covariance, GOOD_COV, GOOD_COV)
    assert fields == ImuFields(orientation=usable, angular_velocity=True,
                               linear_acceleration=True)


def _observer() -> FusionObserver:
    return FusionObserver(FORWARD, VARIANCES, mode=FusionMode.FILTER,
                          initial_pose=(0.0, 0.0, 0.0), encoder_rate_stride=3,
                          max_wheel_rate_rad_s=MAX_RATE)


def _drive(observer: FusionObserver, steps: int, start: int, reset_at: int | None = None,
           glitch_at: int | None = None) -> list[float]:
    """Drive at 0.4 m/s along x; returns the x estimate after each step."""
    rate = INVERSE @ np.array([0.4, 0.0, 0.0])
    xs = []
    offset = np.zeros(4)
    for k in range(start, start + steps):
        t = k * DT
        phi = rate * t
        if reset_at is not None and k == reset_at:
            offset = phi.copy()  # the counters restart from zero here
        sample = phi - offset
        if glitch_at is not None and k == glitch_at:
            sample = np.zeros(4)
        observer.update_imu(t + DT / 2, 0.0, 0.0, [0.0, 0.0])
        observer.update_encoders(t + DT / 2 + 1e-4, sample)
        estimate = observer.estimate()
        assert estimate is not None
        xs.append(estimate.x)
    return xs


def test_observer_rides_through_a_counter_reset() -> None:
    """The hazard of the fault report: one reset sample moved the estimate 0.5-3.2 m."""
    clean, reset = _observer(), _observer()
    xs_clean = _drive(clean, 500, 0)
    xs_reset = _drive(reset, 500, 0, reset_at=250)
    assert reset.encoder_resets == 1
    worst = float(np.max(np.abs(np.array(xs_clean) - np.array(xs_reset))))
    # The rejected sample's interval is dead-reckoned at the last rate: measured 0.04 mm
    # from the uninterrupted run at constant speed (the zero-order hold of one sample).
    assert worst < 0.001


def test_observer_rejects_a_single_zeroed_sample() -> None:
    clean, glitched = _observer(), _observer()
    xs_clean = _drive(clean, 300, 0)
    xs_glitch = _drive(glitched, 300, 0, glitch_at=150)
    assert glitched.encoder_resets == 0
    # measured 0.04 mm: the estimate holds over the rejected sample's 4 ms
    assert float(np.max(np.abs(np.array(xs_clean) - np.array(xs_glitch)))) < 0.001


def test_observer_verdicts_name_the_reason() -> None:
    observer = _observer()
    assert observer.update_encoders(0.0, np.zeros(4)) is Verdict.ACCEPTED
    assert observer.update_encoders(0.0, np.zeros(4)) is Verdict.OUT_OF_ORDER
    assert observer.update_encoders(0.004, np.full(4, math.nan)) is Verdict.NON_FINITE
    assert observer.update_encoders(0.004, np.full(4, 30.0)) is Verdict.IMPLAUSIBLE_JUMP
    assert observer.update_imu(0.001, 0.0, 0.0, [0.0, 0.0]) is Verdict.ACCEPTED
    ignored = ImuFields(orientation=False, angular_velocity=True, linear_acceleration=True)
    # A field marked unusable is ignored, even when its value is not finite.
    assert observer.update_imu(0.002, 0.0, math.nan, [0.0, 0.0], ignored) is (
        Verdict.FIELD_IGNORED)
    assert observer.update_imu(0.003, math.inf, 0.0, [0.0, 0.0], ignored) is (
        Verdict.NON_FINITE)


def test_ignored_absolute_yaw_leaves_the_yaw_to_the_gyro() -> None:
    """A compass field marked absent (covariance -1) must not pull the yaw to its value."""
    observer = _observer()
    no_compass = ImuFields(orientation=False, angular_velocity=True, linear_acceleration=True)
    observer.update_imu(0.0, 0.0, 0.0, [0.0, 0.0])
    for k in range(1, 251):  # 1 s turning at 0.5 rad/s, the compass field reading garbage
        observer.update_imu(k * DT, 0.5, 3.0, [0.0, 0.0], no_compass)
    estimate = observer.estimate()
    assert estimate is not None
    assert abs(estimate.yaw - 0.5) < 0.01  # the gyro's integral; the garbage would give 3
