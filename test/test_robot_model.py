"""The generated URDF: shipped copy in sync, geometry that matches the kinematics model."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from omni_humanoid_core.robot_config import (
    RobotConfigError,
    load_robot_config,
    parse_robot_config,
)
from omni_humanoid_sim import robot_model

CFG = load_robot_config()


def test_shipped_urdf_matches_generator() -> None:
    """urdf/omni_humanoid.urdf is exactly what robot.yaml generates (regenerate with
    ``python -m omni_humanoid_sim.robot_model``)."""
    assert robot_model.SHIPPED_URDF.read_text() == robot_model.build_urdf(CFG)


def test_check_command_reports_up_to_date() -> None:
    assert robot_model.main(["--check"]) == 0


def test_urdf_names_and_counts() -> None:
    root = ET.fromstring(robot_model.build_urdf(CFG))
    joints = {j.get("name"): j for j in root.iter("joint")}
    n = CFG.base.rollers_per_wheel
    fixed = {"imu_link_joint", "left_arm_base_link_joint", "right_arm_base_link_joint"}
    assert len(joints) == 4 * (1 + n) + 1 + 6 + len(fixed)
    assert {name for name, j in joints.items() if j.get("type") == "fixed"} == fixed
    for wheel in CFG.base.wheel_names:
        assert joints[wheel].get("type") == "continuous"
        for j in range(n):
            assert joints[robot_model.roller_joint(wheel, j)].get("type") == "continuous"
    for arm in CFG.arms.names:
        for name in CFG.arms.joint_names(arm):
            assert joints[name].get("type") == "revolute"
    assert joints[CFG.trunk.yaw_joint].get("type") == "revolute"


@pytest.mark.parametrize("index", range(4))
def test_bottom_roller_axis_is_the_drive_direction(index: int) -> None:
    """With 45-degree rollers the contact roller's axis is beta_k = alpha_k - 90 deg."""
    alpha = CFG.base.wheel_angles_rad[index]
    beta = alpha - math.pi / 2.0
    axis = robot_model.bottom_roller_axis(CFG.base, alpha)
    assert_allclose(axis, [math.cos(beta), math.sin(beta), 0.0], atol=1e-12)


def test_wheel_axles_point_outward() -> None:
    root = ET.fromstring(robot_model.build_urdf(CFG))
    joints = {j.get("name"): j for j in root.iter("joint")}
    for wheel, alpha in zip(CFG.base.wheel_names, CFG.base.wheel_angles_rad, strict=True):
        origin = [float(v) for v in joints[wheel].find("origin").get("xyz").split()]
        axis = [float(v) for v in joints[wheel].find("axis").get("xyz").split()]
        length = CFG.base.wheel_center_distance_m
        assert_allclose(origin[:2], [length * math.cos(alpha), length * math.sin(alpha)],
                        atol=1e-8)
        assert axis[1] * origin[1] > 0.0 and axis[0] == 0.0 and axis[2] == 0.0


def test_roller_envelope_mean_radius_is_r() -> None:
    """Hub height over one roller pitch, R_c cos(theta) + rho, averages to r."""
    base = CFG.base
    half = math.pi / base.rollers_per_wheel
    theta = np.linspace(-half, half, 20001)
    height = robot_model.roller_centre_radius_m(base) * np.cos(theta) + base.roller_radius_m
    assert abs(height.mean() - base.wheel_radius_m) < 1e-6
    assert height.max() - height.min() < 1e-3  # smooth ride: under 1 mm of bump


@pytest.mark.parametrize("rpy", [(0.1, -0.4, 2.0), (0.0, math.pi / 2, 0.3), (1.0, -1.2, -3.0),
                                 (0.0, -math.pi / 2, 1.0)])
def test_rotation_to_rpy_round_trip(rpy: tuple[float, float, float]) -> None:
    roll, pitch, yaw = rpy

    def rz(a: float) -> np.ndarray:
        return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0],
                         [0, 0, 1]])

    def ry(a: float) -> np.ndarray:
        return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0],
                         [-math.sin(a), 0, math.cos(a)]])

    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)],
                         [0, math.sin(a), math.cos(a)]])

    rotation = rz(yaw) @ ry(pitch) @ rx(roll)
    r2, p2, y2 = robot_model.rotation_to_rpy(rotation)
    assert_allclose(rz(y2) @ ry(p2) @ rx(r2), rotation, atol=1e-9)


def test_inertia_formulas() -> None:
    assert robot_model.box_inertia(12.0, (1.0, 2.0, 3.0)) == pytest.approx((13.0, 10.0, 5.0))
    axial, transverse = robot_model.cylinder_inertia(2.0, 0.5, 3.0)
    assert axial == pytest.approx(0.25) and transverse == pytest.approx(2.0 * (0.75 + 9) / 12)
    assert robot_model.sphere_inertia(5.0, 1.0) == pytest.approx(2.0)


def test_roller_keys_are_validated() -> None:
    data = yaml.safe_load(Path(CFG.source).read_text())
    data["base"]["roller_radius_m"] = data["base"]["wheel_radius_m"]
    with pytest.raises(RobotConfigError, match="roller_radius_m"):
        parse_robot_config(data)
    del data["base"]["roller_contact_stiffness_n_m"]
    data["base"]["roller_radius_m"] = 0.01
    with pytest.raises(RobotConfigError, match="roller_contact_stiffness_n_m"):
        parse_robot_config(data)


@pytest.mark.parametrize(
    ("rows", "match"),
    [
        ("not a list", "list of"),
        ([[0.0, 1.0]], "3 finite numbers"),
        ([[0.0, 1.0, math.nan]], "3 finite numbers"),
        ([[360.0, 1.0, 0.0]], "direction in"),
        ([[0.0, 1.2, 0.0]], "scale"),
        ([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]], "increase"),
    ],
)
@pytest.mark.parametrize("key", ["odometry_direction_table",
                                 "odometry_roller_phase_direction_table"])
def test_odometry_direction_table_is_validated(rows: object, match: str, key: str) -> None:
    data = yaml.safe_load(Path(CFG.source).read_text())
    data["base"][f"{key}_deg"] = rows
    with pytest.raises(RobotConfigError, match=f"base\\.{key}_deg.*{match}"):
        parse_robot_config(data)
    data["base"][f"{key}_deg"] = [[90.0, 1.01, -0.5]]
    (row,) = getattr(parse_robot_config(data).base, key)
    assert row == pytest.approx((math.pi / 2, 1.01, math.radians(-0.5)))


def test_frame_links_leave_the_kinematics_unchanged() -> None:
    """The plant's model has no frame-only link, and each shoulder sits where the shipped
    URDF puts it through its arm base link (trunk -> base link -> shoulder joint)."""
    plain = ET.fromstring(robot_model.build_urdf(CFG, frame_links=False))
    shipped = ET.fromstring(robot_model.build_urdf(CFG))
    assert all(j.get("type") != "fixed" for j in plain.iter("joint"))
    assert {link.get("name") for link in shipped.iter("link")} - {
        link.get("name") for link in plain.iter("link")} == {
        "imu_link", "left_arm_base_link", "right_arm_base_link"}

    def origin(root: ET.Element, name: str) -> list[float]:
        joint = next(j for j in root.iter("joint") if j.get("name") == name)
        return [float(v) for v in joint.find("origin").get("xyz").split()]

    for arm in CFG.arms.names:
        shoulder = CFG.arms.joint_names(arm)[0]
        via_base = np.add(origin(shipped, f"{arm}_base_link_joint"), origin(shipped, shoulder))
        assert_allclose(via_base, origin(plain, shoulder), atol=0.0)
        parent = next(j for j in shipped.iter("joint") if j.get("name") == shoulder)
        assert parent.find("parent").get("link") == f"{arm}_base_link"
