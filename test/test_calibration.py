"""Odometry calibration: robot.yaml's body_axis_gains are what the plant really does."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from omni_humanoid_control.kinematics import BaseKinematics
from omni_humanoid_control.robot_config import load_robot_config
from omni_humanoid_sim.calibrate import calibrate_body_gains


def test_shipped_gains_match_a_fresh_calibration() -> None:
    cfg = load_robot_config()
    measured = calibrate_body_gains(cfg)
    # The physics is deterministic: a re-measurement agrees to well within 0.2 %.
    assert_allclose(measured, cfg.base.body_axis_gains, atol=2e-3)
    # And the lateral gain is the lowest, as the roller-tilt argument predicts.
    assert measured[1] < measured[0]


def test_gains_scale_the_maps() -> None:
    cfg = load_robot_config()
    kin = BaseKinematics.from_geometry(cfg.base)
    g = np.array(cfg.base.body_axis_gains)
    # The inverse asks for 1/g more wheel motion, the forward reads back g times less.
    geometric = BaseKinematics.from_parameters(
        wheel_angles_rad=cfg.base.wheel_angles_rad, wheel_radius_m=cfg.base.wheel_radius_m,
        wheel_center_distance_m=cfg.base.wheel_center_distance_m,
        roller_angle_rad=cfg.base.roller_angle_rad)
    twist = np.array([0.3, -0.2, 0.5])
    assert_allclose(kin.inverse(twist), geometric.inverse(twist / g), rtol=1e-12)
    assert_allclose(kin.forward(kin.inverse(twist)), twist, atol=1e-12)
