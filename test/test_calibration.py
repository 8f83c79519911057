"""Odometry calibration: robot.yaml's body_axis_gains and direction tables are what the
plant really does."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from omni_humanoid_core.kinematics import BaseKinematics
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_sim.calibrate import (
    TABLE_ACCEL_M_S2,
    TABLE_SPEED_M_S,
    Drive,
    Move,
    calibrate_body_gains,
    calibrate_direction_table,
    calibrate_odometry_lag,
    drive,
)
from omni_humanoid_sim.odometry_moves import drive_track
from omni_humanoid_sim.odometry_results import track_result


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


def test_shipped_direction_table_matches_a_fresh_calibration() -> None:
    cfg = load_robot_config()
    shipped = {round(math.degrees(d)): (scale, math.degrees(rot))
               for d, scale, rot in cfg.base.odometry_direction_table}
    for direction, scale, rotation_deg in calibrate_direction_table(cfg, (0.0, 135.0, 180.0)):
        assert scale == pytest.approx(shipped[round(direction)][0], abs=3e-4)
        assert rotation_deg == pytest.approx(shipped[round(direction)][1], abs=0.02)


def test_shipped_roller_phase_table_matches_a_fresh_calibration() -> None:
    # The table of the observer's odometry_roller_phase, fitted on RollerPhaseForward's
    # odometry: on the diagonals its rotation is about half the constant map's (45 deg:
    # 0.13 against 0.21 deg; 135 deg: 0.00 against -0.11), elsewhere within 0.01 deg.
    cfg = load_robot_config()
    shipped = {round(math.degrees(d)): (scale, math.degrees(rot))
               for d, scale, rot in cfg.base.odometry_roller_phase_direction_table}
    constant = {round(math.degrees(d)): math.degrees(rot)
                for d, _, rot in cfg.base.odometry_direction_table}
    for direction, scale, rotation_deg in calibrate_direction_table(cfg, (45.0, 135.0),
                                                                    roller_phase=True):
        assert scale == pytest.approx(shipped[round(direction)][0], abs=3e-4)
        assert rotation_deg == pytest.approx(shipped[round(direction)][1], abs=0.02)
        assert abs(rotation_deg - constant[round(direction)]) > 0.05


@pytest.mark.parametrize("direction_deg", [97.5, 172.5])
def test_direction_table_corrects_an_unmeasured_direction(direction_deg: float) -> None:
    # Halfway between two table rows: the interpolated correction must still bring the
    # odometry to the true displacement, where the axis gains alone are off.
    cfg = load_robot_config()
    kin = BaseKinematics.from_geometry(cfg.base)
    heading = math.radians(direction_deg)
    twist = np.array([math.cos(heading), math.sin(heading), 0.0]) * TABLE_SPEED_M_S
    move = drive(cfg, kin, twist, TABLE_ACCEL_M_S2, hold_yaw=True)
    distance = float(np.hypot(*move.true_xy_m))
    plain = float(np.hypot(*(move.odometry_xy_m - move.true_xy_m))) / distance
    corrected = OdometryCorrection.from_geometry(cfg.base).apply(move.odometry_xy_m)
    residual = float(np.hypot(*(corrected - move.true_xy_m))) / distance
    # measured: 97.5 deg 0.165 % -> 0.056 %, 172.5 deg 0.305 % -> 0.029 % (15-deg rows;
    # near the diagonals, where the rotation peaks sharply, midpoints keep up to 0.12 %)
    assert residual < 0.001, (plain, residual)
    assert residual < plain / 2.0, (plain, residual)


def test_shipped_odometry_lag_matches_a_fresh_calibration() -> None:
    # 8.98 ms measured, shipped rounded to 9.0 ms.
    assert calibrate_odometry_lag(load_robot_config()) == pytest.approx(
        load_robot_config().base.odometry_lag_s, abs=2e-4)


def test_the_odometry_lag_brings_the_moving_odometry_to_the_truth() -> None:
    # Another direction and speed than the calibration's (20 deg, 0.25 m/s): during the
    # move the corrected odometry leads the body by lag x velocity (2.2 mm at cruise);
    # less that, it follows the truth to a tenth (measured 1.83 -> 0.18 mm RMS). The
    # velocity is the odometry's own, as the observer has it.
    cfg = load_robot_config()
    heading = math.radians(20.0)
    samples: list[Move] = []
    with Drive(cfg, BaseKinematics.from_geometry(cfg.base),
               correction=OdometryCorrection.from_geometry(cfg.base),
               on_sample=samples.append) as plant:
        plant.leg(np.array([math.cos(heading), math.sin(heading), 0.0]) * 0.25,
                  TABLE_ACCEL_M_S2, hold_yaw=True, cruise_s=1.0)
        dt = plant.command_period_s
    odometry = np.array([m.corrected_xy_m for m in samples])
    true = np.array([m.true_xy_m for m in samples])
    lagged = odometry - cfg.base.odometry_lag_s * np.gradient(odometry, dt, axis=0)
    before = float(np.sqrt(np.mean(np.sum((odometry - true) ** 2, axis=1))))
    after = float(np.sqrt(np.mean(np.sum((lagged - true) ** 2, axis=1))))
    assert after < 0.3 * before, (before, after)


def test_a_diagonal_swings_where_an_axis_holds_a_line() -> None:
    # docs/equations.md, "the long tracks": along +y the lateral error is a steady
    # rotation that the table's row holds; along a diagonal it swings back and forth by
    # several mm about any straight line, which no direction table can hold.
    cfg = load_robot_config()
    axis = track_result(90.0, drive_track(cfg, 90.0))
    table_row = OdometryCorrection.from_geometry(cfg.base).gain(math.radians(90.0))
    assert axis["distance_m"] > 2.5
    assert axis["gains_only"]["rotation_deg"] == pytest.approx(
        math.degrees(math.atan2(table_row.imag, table_row.real)), abs=0.01)
    assert axis["with_table"]["off_line_mm"] < 0.3
    assert abs(axis["with_table"]["final_mm"]) < 0.3
    diagonal = track_result(45.0, drive_track(cfg, 45.0))
    lateral = [gains_only for _, gains_only, *_ in diagonal["samples"]]
    assert min(lateral) < -4.0 and max(lateral) > 1.0  # away, then back past zero
    assert diagonal["gains_only"]["off_line_mm"] > 3.0
    assert diagonal["with_table"]["off_line_mm"] > 3.0
    # the roller-phase map follows the slow wheels' rollers: the swing is mostly gone
    assert diagonal["roller_phase"]["off_line_mm"] < 0.5 * diagonal["gains_only"]["off_line_mm"]
