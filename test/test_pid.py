"""PID baseline core on an ideal integrator plant defined in this test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from omni_humanoid_core.kinematics import rotate_world_to_body
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.pid import PidGains, PidPositionController

LIMITS = AxisLimits(max_velocity=(0.4, 0.4, 1.0), max_acceleration=(0.8, 0.8, 2.0))


def run(goal: tuple[float, float, float], gains: PidGains, seconds: float = 15.0,
        dt: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    pid = PidPositionController(gains, LIMITS)
    pose = np.zeros(3)
    velocities = []
    for _ in range(int(seconds / dt)):
        v = pid.update(goal, pose, dt)
        velocities.append(v)
        pose = pose + v * dt
    return pose, np.array(velocities)


def test_pid_reaches_goal_within_limits() -> None:
    pose, vel = run((1.0, 0.5, 0.0), PidGains(kp=1.2, ki=0.1, kd=0.05, integral_limit=0.05))
    assert np.linalg.norm(pose[:2] - [1.0, 0.5]) < 5e-3
    assert np.max(np.abs(vel[:, :2])) <= 0.4 + 1e-12
    acc = np.diff(vel, axis=0) / 0.02
    assert np.max(np.abs(acc[:, 0])) <= 0.8 + 1e-9
    assert np.max(np.abs(acc[:, 1])) <= 0.8 + 1e-9


def test_pid_limits_bind_along_the_body_axes_at_45_deg() -> None:
    # The limits are the base's: at heading 45 deg a move along odom x may reach
    # 0.4 sqrt(2) m/s there, while each body axis stays within 0.4 m/s.
    yaw = math.radians(45.0)
    pid = PidPositionController(PidGains(kp=1.2, ki=0.0, kd=0.0, integral_limit=0.05), LIMITS)
    pose = np.array([0.0, 0.0, yaw])
    peak_x, peak_body = 0.0, 0.0
    for _ in range(int(10.0 / 0.02)):
        v = pid.update((3.0, 0.0, yaw), pose, 0.02)
        pose = pose + v * 0.02
        peak_x = max(peak_x, float(v[0]))
        body = rotate_world_to_body(v, float(pose[2]))
        peak_body = max(peak_body, float(np.max(np.abs(body[:2]))))
    assert peak_body <= 0.4 + 1e-12
    assert peak_x == pytest.approx(0.4 * math.sqrt(2.0), rel=1e-9)
    assert np.linalg.norm(pose[:2] - [3.0, 0.0]) < 5e-3


def test_pid_proportional_term_value() -> None:
    # First step, no rate limit hit: v = kp * e, then the acceleration limit of 0.8 * dt.
    pid = PidPositionController(PidGains(kp=1.0, ki=0.0, kd=0.0, integral_limit=1.0), LIMITS)
    v = pid.update((0.1, 0.0, 0.0), np.zeros(3), 0.02)
    assert_allclose(v, [0.8 * 0.02, 0.0, 0.0])


def test_integral_is_clamped_and_reset() -> None:
    pid = PidPositionController(PidGains(kp=1.0, ki=1.0, kd=0.0, integral_limit=0.05), LIMITS)
    for _ in range(100):
        pid.update((3.0, 0.0, 0.0), np.zeros(3), 0.02)
    assert pid.integral[0] == pytest.approx(0.05)
    pid.reset()
    assert_allclose(pid.integral, 0.0)


def test_bad_gains_and_inputs_rejected() -> None:
    with pytest.raises(ValueError, match="gains"):
        PidGains(kp=0.0, ki=0.0, kd=0.0, integral_limit=1.0)
    pid = PidPositionController(PidGains(1.0, 0.0, 0.0, 1.0), LIMITS)
    with pytest.raises(ValueError, match="finite"):
        pid.update((math.nan, 0.0, 0.0), np.zeros(3), 0.02)
