"""Base kinematics: K, K+, the 4x3 map, rotations (eqs 9-17, 30; docs/equations.md errata 1-2)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from omni_humanoid_core.kinematics import (
    SINGULAR_TOL,
    BaseKinematics,
    KinematicsMode,
    k_matrix,
    k_pseudo_inverse,
    rotate_body_to_world,
    rotate_world_to_body,
)
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_core.roller_phase import RollerPhaseForward, roller_tilt_rad

ANGLES = np.radians([45.0, 135.0, 225.0, 315.0])
R, L = 0.05, 0.25


def physical() -> BaseKinematics:
    return BaseKinematics.from_parameters(
        wheel_angles_rad=ANGLES, wheel_radius_m=R, wheel_center_distance_m=L,
        roller_angle_rad=math.radians(45.0),
    )


def test_k_matrix_columns_are_drive_directions() -> None:
    # beta_1 = 45 - 90 = -45 deg: (cos, sin) = (0.7071, -0.7071)
    k = k_matrix(ANGLES)
    assert_allclose(k[:, 0], [math.sqrt(0.5), -math.sqrt(0.5)], atol=1e-12)
    assert_allclose(k[:, 1], [math.sqrt(0.5), math.sqrt(0.5)], atol=1e-12)


def test_k_k_transpose_is_twice_identity() -> None:
    # Erratum 1: K K^T = 2 I for the 45/135/225/315 layout, so K+ = K^T / 2.
    k = k_matrix(ANGLES)
    assert_allclose(k @ k.T, 2.0 * np.eye(2), atol=1e-12)
    assert_allclose(k_pseudo_inverse(k), k.T / 2.0, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 2 * math.pi), min_size=4, max_size=4))
def test_k_k_plus_is_identity_and_equals_moore_penrose(angles: list[float]) -> None:
    k = k_matrix(angles)
    smallest = np.linalg.svd(k @ k.T, compute_uv=False)[-1]
    if smallest < SINGULAR_TOL:  # the function's own threshold
        with pytest.raises(ValueError, match="singular"):
            k_pseudo_inverse(k)
        return
    # Between the threshold and 1e-6 the layout is accepted but so ill-conditioned that
    # no 1e-8 accuracy can be claimed (hypothesis found such a layout): not checked.
    assume(smallest >= 1e-6)
    k_plus = k_pseudo_inverse(k)
    assert_allclose(k @ k_plus, np.eye(2), atol=1e-8)
    assert_allclose(k_plus, np.linalg.pinv(k), atol=1e-8)


def test_singular_geometry_is_rejected() -> None:
    # All four wheels drive along the same line: K K^T has rank 1.
    with pytest.raises(ValueError, match="singular"):
        BaseKinematics.from_parameters(
            wheel_angles_rad=np.radians([90.0, 90.0, 270.0, 270.0]), wheel_radius_m=R,
            wheel_center_distance_m=L, roller_angle_rad=math.radians(45.0),
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"wheel_radius_m": 0.0}, "wheel_radius_m"),
        ({"wheel_center_distance_m": -1.0}, "wheel_center_distance_m"),
        ({"roller_angle_rad": 0.0}, "roller_angle_rad"),
        ({"wheel_angles_rad": [0.0, 1.0, 2.0]}, "wheel_angles_rad"),
    ],
)
def test_bad_parameters_are_rejected(kwargs: dict[str, object], match: str) -> None:
    base: dict[str, object] = {
        "wheel_angles_rad": ANGLES, "wheel_radius_m": R, "wheel_center_distance_m": L,
        "roller_angle_rad": math.radians(45.0),
    }
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        BaseKinematics.from_parameters(**base)  # type: ignore[arg-type]


def test_physical_inverse_matches_hand_derivation() -> None:
    # vx = 0.1 m/s: phi_dot_k = cos(beta_k) * 0.1 / (0.05 cos 45) = +-2 rad/s
    kin = physical()
    assert kin.effective_radius_m == pytest.approx(R * math.sqrt(0.5))
    assert_allclose(kin.inverse([0.1, 0.0, 0.0]), [2.0, 2.0, -2.0, -2.0], atol=1e-12)
    assert_allclose(kin.inverse([0.0, 0.1, 0.0]), [-2.0, 2.0, 2.0, -2.0], atol=1e-12)
    # wz = 1 rad/s: every wheel sees -L wz / r_eff = -0.25 / 0.035355 = -7.0711 rad/s
    assert_allclose(kin.inverse([0.0, 0.0, 1.0]), [-L / (R * math.sqrt(0.5))] * 4, atol=1e-9)


@pytest.mark.parametrize(
    ("twist", "axis"),
    [([0.3, 0, 0], 0), ([0, 0.3, 0], 1), ([0, 0, 0.8], 2)],
    ids=["+x forward", "+y left", "+yaw counter-clockwise"],
)
def test_sign_per_axis_rep103(twist: list[float], axis: int) -> None:
    # A positive twist on one axis maps to wheel rates whose forward image is that twist
    # alone, positive on that axis (REP-103: +x forward, +y left, +yaw CCW).
    kin = physical()
    back = kin.forward(kin.inverse(twist))
    assert back[axis] > 0.0
    assert_allclose(np.delete(back, axis), 0.0, atol=1e-12)
    # Wheel fl (alpha 45 deg) rolls positively for +x and negatively for +y and +yaw.
    fl = kin.inverse(twist)[0]
    assert (fl > 0.0) == (axis == 0)


@settings(max_examples=50, deadline=None)
@given(st.tuples(*[st.floats(-2.0, 2.0)] * 3))
def test_forward_inverse_round_trip(twist: tuple[float, float, float]) -> None:
    for mode in KinematicsMode:
        kin = BaseKinematics.from_parameters(
            wheel_angles_rad=ANGLES, wheel_radius_m=R, wheel_center_distance_m=L,
            roller_angle_rad=math.radians(45.0), mode=mode,
        )
        assert_allclose(kin.forward(kin.inverse(twist)), twist, atol=1e-9)
        assert_allclose(kin.forward_matrix @ kin.inverse_matrix, np.eye(3), atol=1e-9)


def test_wheel_space_round_trip_on_consistent_rates() -> None:
    # Rates in the range of the inverse map come back unchanged (eq 30 increments too).
    kin = physical()
    phi = kin.inverse([0.2, -0.1, 0.5])
    assert_allclose(kin.inverse(kin.forward(phi)), phi, atol=1e-9)


def test_paper_model_is_eq9_and_differs_by_two_over_sin_gamma() -> None:
    paper = BaseKinematics.from_parameters(
        wheel_angles_rad=ANGLES, wheel_radius_m=R, wheel_center_distance_m=L,
        roller_angle_rad=math.radians(45.0), mode=KinematicsMode.PAPER,
    )
    k = k_matrix(ANGLES)
    # eq. (9): u_dot = r K phi_dot on the (x, y) rows
    assert_allclose(paper.forward_matrix[:2], R * k, atol=1e-12)
    # Erratum 1: the physical forward gain is (r sin(gamma) / 2) K, 2 sqrt(2) smaller
    ratio = paper.forward_matrix[:2] / physical().forward_matrix[:2]
    assert_allclose(ratio, 2.0 * math.sqrt(2.0), rtol=1e-9)


def test_encoder_yaw_form_of_note_4() -> None:
    # Erratum 4: wz = -(r_eff / 4L) sum(phi_dot)
    kin = physical()
    phi = np.array([1.0, -2.0, 0.5, 3.0])
    assert kin.forward(phi)[2] == pytest.approx(-kin.effective_radius_m / (4 * L) * phi.sum())


def test_rotations() -> None:
    # A body +x vector of a robot facing +y (yaw 90 deg) points along world +y.
    assert_allclose(rotate_body_to_world([1.0, 0.0], math.pi / 2), [0.0, 1.0], atol=1e-12)
    assert_allclose(rotate_world_to_body([0.0, 1.0, 0.3], math.pi / 2), [1.0, 0.0, 0.3],
                    atol=1e-12)


def test_non_finite_twist_rejected() -> None:
    with pytest.raises(ValueError, match="finite"):
        physical().inverse([math.nan, 0.0, 0.0])


def test_from_robot_yaml() -> None:
    cfg = load_robot_config()
    kin = BaseKinematics.from_geometry(cfg.base)
    assert kin.mode is KinematicsMode.PHYSICAL
    assert kin.wheel_center_distance_m == cfg.base.wheel_center_distance_m
    assert kin.effective_radius_m == pytest.approx(
        cfg.base.wheel_radius_m * math.sin(cfg.base.roller_angle_rad))


# --- the odometry direction table -------------------------------------------------------

FINITE = st.floats(-2.0, 2.0, allow_nan=False)


@given(FINITE, FINITE)
def test_identity_correction_changes_nothing(vx: float, vy: float) -> None:
    assert_allclose(OdometryCorrection.identity().apply([vx, vy]), [vx, vy], atol=0.0)
    assert_allclose(OdometryCorrection.from_table([], [], []).apply([vx, vy]), [vx, vy])


@given(st.floats(0.0, 2.0 * math.pi, exclude_max=True), st.floats(0.01, 2.0))
def test_uniform_table_scales_and_rotates_every_direction(heading: float, speed: float) -> None:
    table = OdometryCorrection.from_table(np.radians([0.0, 120.0, 240.0]), [1.01] * 3,
                                          [math.radians(0.5)] * 3)
    v = speed * np.array([math.cos(heading), math.sin(heading)])
    out = table.apply(v)
    assert float(np.hypot(*out)) == pytest.approx(1.01 * speed, rel=1e-12)
    turned = math.atan2(v[0] * out[1] - v[1] * out[0], float(v @ out))
    assert turned == pytest.approx(math.radians(0.5), abs=1e-12)


def test_correction_interpolates_between_rows_and_across_zero() -> None:
    table = OdometryCorrection.from_table(np.radians([10.0, 90.0, 180.0, 270.0]),
                                          [1.02, 1.0, 0.98, 1.0], [0.0, 0.0, 0.0, 0.0])
    assert table.gain(math.radians(135.0)) == pytest.approx(0.99)  # halfway 90 -> 180
    # 270 deg -> 370 deg (= 10 deg) is the wrap-around interval, both ways of naming it
    assert table.gain(math.radians(320.0)) == pytest.approx(1.01)
    assert table.gain(math.radians(-40.0)) == pytest.approx(1.01)
    assert table.gain(math.radians(10.0)) == pytest.approx(1.02)
    assert_allclose(table.apply([0.0, 0.0]), [0.0, 0.0])  # at rest nothing to correct
    assert_allclose(table.apply([-0.5, 0.0]), [-0.49, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("directions", "scales", "rotations", "match"),
    [
        ([0.0, 1.0], [1.0], [0.0, 0.0], "length"),
        ([1.0, 0.5], [1.0, 1.0], [0.0, 0.0], "increase"),
        ([0.0, 7.0], [1.0, 1.0], [0.0, 0.0], "increase"),
        ([0.0], [0.0], [0.0], "positive"),
        ([0.0], [math.nan], [0.0], "finite"),
    ],
)
def test_correction_rejects_bad_tables(directions: list[float], scales: list[float],
                                       rotations: list[float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        OdometryCorrection.from_table(directions, scales, rotations)
    with pytest.raises(ValueError, match="finite"):
        OdometryCorrection.identity().apply([math.inf, 0.0])


def test_shipped_direction_table_is_loaded() -> None:
    base = load_robot_config().base
    table = OdometryCorrection.from_geometry(base)
    assert table.directions_rad.size == len(base.odometry_direction_table) >= 8
    # robot.yaml's -x row: the plant drives further backwards than the +x gain says
    assert abs(table.gain(math.pi)) > abs(table.gain(0.0))
    phased = OdometryCorrection.from_geometry(base, roller_phase=True)
    assert phased.directions_rad.size == len(base.odometry_roller_phase_direction_table) >= 8
    # the two tables differ on a diagonal (135 deg: -0.11 deg against 0.00)
    assert phased.gain(0.75 * math.pi) != table.gain(0.75 * math.pi)


# -- roller phase ---------------------------------------------------------------------


@given(st.floats(-100.0, 100.0))
def test_the_roller_tilt_is_the_wheel_angle_to_the_nearest_roller(phi: float) -> None:
    pitch = 2.0 * math.pi / 10
    tilt = float(roller_tilt_rad([phi], 10)[0])
    assert -pitch / 2.0 <= tilt < pitch / 2.0 + 1e-12
    assert math.isclose(math.remainder(phi - tilt, pitch), 0.0, abs_tol=1e-9)
    with pytest.raises(ValueError, match="rollers"):
        roller_tilt_rad([phi], 0)


def test_the_roller_phase_map_without_gains_is_the_physical_map_at_a_bottom_roller() -> None:
    base = dataclasses.replace(load_robot_config().base, body_axis_gains=(1.0, 1.0, 1.0))
    constant = BaseKinematics.from_geometry(base)
    phased = RollerPhaseForward(base)
    increments = constant.inverse(np.array([0.3, -0.2, 0.7])) * 0.004
    # every wheel on a roller at the bottom: the tilt is 0 and the rows are the same,
    # but the y and yaw gains are the map's mean over a pitch, so they differ by it
    solved = phased.forward(np.zeros(4), increments) / phased.gains
    assert_allclose(solved, constant.forward(increments), atol=1e-12)
    assert phased.gains[0] == pytest.approx(1.0)
    # the mean of cos(theta) over +-18 deg, sin(pi/10) / (pi/10), is the y gain lost
    assert 1.0 / phased.gains[1] == pytest.approx(math.sin(math.pi / 10) / (math.pi / 10),
                                                  abs=1e-4)


def test_the_roller_phase_map_agrees_with_the_constant_map_on_average() -> None:
    base = load_robot_config().base
    constant = BaseKinematics.from_geometry(base)
    phased = RollerPhaseForward(base)
    tilts = np.linspace(-math.pi / 10, math.pi / 10, 2001)[:-1]
    for twist in np.eye(3):  # +x, +y, a turn: the wheels turn together
        increments = constant.inverse(twist) * 0.004
        mean = np.mean([phased.forward(np.full(4, t), increments) for t in tilts], axis=0)
        # the map takes its mean over MEAN_SAMPLES tilts; this finer grid agrees to 1e-6
        assert_allclose(mean, constant.forward(increments), rtol=1e-6, atol=1e-15)


def test_a_tilted_roller_changes_the_lateral_motion_of_a_diagonal() -> None:
    # The diagonal's two slow wheels (0 and 2) on tilted rollers: the same wheel motion
    # is read as more lateral motion than on level ones, which the constant map misses.
    base = load_robot_config().base
    constant = BaseKinematics.from_geometry(base)
    phased = RollerPhaseForward(base)
    increments = constant.inverse(np.array([0.2828, 0.2828, 0.0])) * 0.004
    level = phased.forward(np.zeros(4), increments)
    tilted = phased.forward(np.array([0.3, 0.0, 0.3, 0.0]), increments)
    lateral = np.array([-1.0, 1.0]) / math.sqrt(2.0)
    assert abs((tilted[:2] - level[:2]) @ lateral) > 1e-6  # micrometres a step
    with pytest.raises(ValueError, match="45-degree"):
        RollerPhaseForward(dataclasses.replace(base, roller_angle_rad=math.radians(30.0)))
    with pytest.raises(ValueError, match="increments"):
        phased.forward(np.zeros(4), [0.0, math.nan, 0.0, 0.0])
