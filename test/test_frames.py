"""REP-105 frames (omni_humanoid_core.frames): known poses, composition, random poses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_humanoid_core import frames
from omni_humanoid_core.robot_config import load_robot_config


def test_estimate_known_pose() -> None:
    footprint, link = frames.estimate_transforms(5, 1.0, -2.0, math.pi / 2.0, 0.11)
    assert (footprint.parent, footprint.child) == ("odom", "base_footprint")
    assert (link.parent, link.child) == ("base_footprint", "base_link")
    assert footprint.stamp_ns == link.stamp_ns == 5
    assert footprint.translation == (1.0, -2.0, 0.0)
    h = math.sqrt(0.5)
    assert footprint.rotation_xyzw == pytest.approx((0.0, 0.0, h, h), abs=1e-15)
    assert link.translation == (0.0, 0.0, 0.11)
    assert link.rotation_xyzw == (0.0, 0.0, 0.0, 1.0)
    # base_link's x axis points along odom's +y at yaw 90 deg, 0.11 m above the floor.
    m = frames.transform_matrix(frames.compose(footprint, link))
    np.testing.assert_allclose(m[:3, 0], (0.0, 1.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(m[:3, 3], (1.0, -2.0, 0.11), atol=1e-15)


def test_truth_known_tilted_pose() -> None:
    q = frames.rpy_quaternion(0.1, -0.05, 2.0)
    footprint, link = frames.truth_transforms(7, (0.5, 0.25, 0.1103), q, 0.11)
    assert (footprint.parent, footprint.child) == ("world", "ground_truth/base_footprint")
    assert (link.parent, link.child) == ("ground_truth/base_footprint", "ground_truth/base_link")
    assert footprint.translation == (0.5, 0.25, 0.0)
    assert footprint.rotation_xyzw == pytest.approx(frames.yaw_quaternion(2.0), abs=1e-15)
    assert link.translation == (0.0, 0.0, 0.1103)
    # The link carries the tilt only: its yaw is zero, its roll and pitch are the truth's.
    assert link.rotation_xyzw == pytest.approx(frames.rpy_quaternion(0.1, -0.05, 0.0),
                                               abs=1e-12)
    whole = frames.compose(footprint, link)
    assert whole.translation == pytest.approx((0.5, 0.25, 0.1103), abs=1e-15)
    assert whole.rotation_xyzw == pytest.approx(q, abs=1e-15)


def test_bad_input_is_refused() -> None:
    with pytest.raises(frames.FrameError, match="x_m"):
        frames.estimate_transforms(0, math.nan, 0.0, 0.0, 0.11)
    with pytest.raises(frames.FrameError, match="zero quaternion"):
        frames.truth_transforms(0, (0.0, 0.0, 0.11), (0.0, 0.0, 0.0, 0.0), 0.11)
    with pytest.raises(frames.FrameError, match="over 1 m"):
        frames.truth_transforms(0, (0.0, 0.0, -3.0), (0.0, 0.0, 0.0, 1.0), 0.11)
    a = frames.estimate_transforms(0, 0.0, 0.0, 0.0, 0.11)
    with pytest.raises(frames.FrameError, match="cannot compose"):
        frames.compose(a[1], a[0])


def test_world_to_odom() -> None:
    same = frames.world_to_odom(3, (1.0, 2.0, 0.5))
    assert (same.parent, same.child, same.stamp_ns) == ("world", "odom", 3)
    assert same.translation == (0.0, 0.0, 0.0)
    assert same.rotation_xyzw == (0.0, 0.0, 0.0, 1.0)
    # Plant spawned at (1, 2, 90 deg) in world, observer started at the odom origin:
    # odom is the start pose.
    moved = frames.world_to_odom(0, (1.0, 2.0, math.pi / 2.0), (0.0, 0.0, 0.0))
    assert moved.translation == pytest.approx((1.0, 2.0, 0.0), abs=1e-15)
    assert moved.rotation_xyzw == pytest.approx(frames.yaw_quaternion(math.pi / 2.0))
    # The start pose, seen through world -> odom -> estimate, is the plant's spawn pose.
    start = frames.estimate_transforms(0, 0.0, 0.0, 0.0, 0.11)[0]
    whole = frames.compose(moved, start)
    assert whole.translation == pytest.approx((1.0, 2.0, 0.0), abs=1e-15)


def test_fixed_frames_from_robot_yaml() -> None:
    cfg = load_robot_config()
    by_child = {f.child: f for f in frames.fixed_frames(cfg)}
    assert set(by_child) == {"imu_link", "left_arm_base_link", "right_arm_base_link"}
    assert by_child["imu_link"].parent == "base_link"
    assert by_child["imu_link"].xyz == (0.0, 0.0, 0.0)
    left, right = by_child["left_arm_base_link"], by_child["right_arm_base_link"]
    assert left.parent == right.parent == "trunk_link"
    t = cfg.trunk
    assert left.xyz == (0.0, t.shoulder_offset_y_m, t.shoulder_height_m)
    assert right.xyz == (0.0, -t.shoulder_offset_y_m, t.shoulder_height_m)
    statics = frames.static_transforms(9, frames.fixed_frames(cfg))
    assert [s.child for s in statics] == ["imu_link", "left_arm_base_link",
                                          "right_arm_base_link"]
    assert all(s.rotation_xyzw == (0.0, 0.0, 0.0, 1.0) and s.stamp_ns == 9 for s in statics)


finite = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(x=finite, y=finite, yaw=angle)
def test_random_estimate_composes_to_pose(x: float, y: float, yaw: float) -> None:
    footprint, link = frames.estimate_transforms(0, x, y, yaw, 0.11)
    whole = frames.compose(footprint, link)
    assert whole.translation == pytest.approx((x, y, 0.11), abs=1e-12)
    got = frames.quaternion_yaw(whole.rotation_xyzw)
    assert (math.cos(got), math.sin(got)) == pytest.approx((math.cos(yaw), math.sin(yaw)),
                                                           abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(x=finite, y=finite, z=st.floats(0.0, 0.5), roll=st.floats(-1.0, 1.0),
       pitch=st.floats(-1.0, 1.0), yaw=angle)
def test_random_truth_composes_to_pose(x: float, y: float, z: float, roll: float,
                                       pitch: float, yaw: float) -> None:
    q = frames.rpy_quaternion(roll, pitch, yaw)
    footprint, link = frames.truth_transforms(0, (x, y, z), q, 0.11)
    assert footprint.translation[2] == 0.0
    assert link.translation[:2] == (0.0, 0.0)
    whole = frames.compose(footprint, link)
    assert whole.translation == pytest.approx((x, y, z), abs=1e-12)
    # Same rotation (q and -q are the same rotation).
    sign = math.copysign(1.0, float(np.dot(whole.rotation_xyzw, q)))
    assert np.allclose(np.multiply(sign, whole.rotation_xyzw), q, atol=1e-12)
    # The footprint is level: its rotation is about z only.
    assert footprint.rotation_xyzw[:2] == (0.0, 0.0)


def test_rpy_quaternion_matches_urdf_order() -> None:
    # Rz(yaw) Ry(pitch) Rx(roll): roll first, in the fixed frame.
    q = frames.rpy_quaternion(0.3, 0.2, 0.1)
    expect = frames.quaternion_multiply(
        frames.quaternion_multiply(frames.yaw_quaternion(0.1), (0.0, math.sin(0.1), 0.0,
                                                                 math.cos(0.1))),
        (math.sin(0.15), 0.0, 0.0, math.cos(0.15)))
    assert q == pytest.approx(expect, abs=1e-15)
    assert frames.rotate(frames.yaw_quaternion(math.pi / 2.0), (1.0, 0.0, 0.0)) == \
        pytest.approx((0.0, 1.0, 0.0), abs=1e-15)


def test_arm_for_frame_takes_the_arm_base_links_only() -> None:
    arms = load_robot_config().arms.names
    assert frames.arm_for_frame("left_arm_base_link", arms) == "left_arm"
    assert frames.arm_for_frame("right_arm_base_link", arms) == "right_arm"
    for old in ("left_arm", "base_link", ""):
        with pytest.raises(frames.FrameError, match="no arm base"):
            frames.arm_for_frame(old, arms)


def test_base_height_is_the_chassis_centre() -> None:
    cfg = load_robot_config()
    assert frames.base_height_m(cfg) == pytest.approx(
        cfg.base.chassis_bottom_height_m + cfg.base.chassis_size_m[2] / 2.0)
    assert frames.base_height_m(cfg) == pytest.approx(0.11)
    assert set(frames.DOCUMENTED_FRAMES) == {
        "world", "odom", "base_footprint", "ground_truth/base_footprint",
        "ground_truth/base_link"}
