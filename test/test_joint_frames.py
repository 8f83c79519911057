"""omni_humanoid_core.joint_frames: the moving joints' transforms, against PyBullet too."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_humanoid_core import frames
from omni_humanoid_core.joint_frames import Joint, JointFrames, joint_transform, parse_joints
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_sim.robot_model import SHIPPED_URDF, build_urdf

CFG = load_robot_config()
URDF = build_urdf(CFG)
JOINTS = parse_joints(URDF)
MODEL = JointFrames(JOINTS)
BY_NAME = {j.name: j for j in JOINTS}


def _same_rotation(a: tuple[float, ...], b: tuple[float, ...], tol: float = 1e-12) -> bool:
    return abs(abs(float(np.dot(a, b))) - 1.0) < tol


def test_the_urdf_has_its_moving_joints() -> None:
    kinds = [j.kind for j in JOINTS]
    wheels = len(CFG.base.wheel_names)
    rollers = wheels * CFG.base.rollers_per_wheel
    assert kinds.count("continuous") == wheels + rollers
    assert kinds.count("revolute") == 1 + 3 * len(CFG.arms.names)
    assert len(MODEL.joints) == len(JOINTS) - kinds.count("fixed")
    # The shipped file is the generated one, so a bag's frames match either.
    assert parse_joints(SHIPPED_URDF.read_text()) == JOINTS


def test_the_fixed_joints_are_the_fixed_frames() -> None:
    fixed = {(j.parent, j.child): j for j in JOINTS if j.kind == "fixed"}
    want = frames.fixed_frames(CFG)
    assert set(fixed) == {(f.parent, f.child) for f in want}
    for f in want:
        assert np.allclose(fixed[(f.parent, f.child)].xyz, f.xyz, atol=1e-8)
        assert np.allclose(fixed[(f.parent, f.child)].rpy, f.rpy, atol=1e-8)


def test_zero_position_is_the_origin() -> None:
    names = [j.name for j in MODEL.joints]
    for t, j in zip(MODEL.transforms(5, names, [0.0] * len(names)), MODEL.joints, strict=True):
        assert (t.parent, t.child, t.stamp_ns) == (j.parent, j.child, 5)
        assert t.translation == j.xyz
        assert _same_rotation(t.rotation_xyzw, frames.rpy_quaternion(*j.rpy))


def test_a_quarter_turn_about_z_and_a_prismatic_slide() -> None:
    j = Joint("j", "revolute", "a", "b", (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    t = joint_transform(j, math.pi / 2.0, 7)
    assert t.translation == (1.0, 2.0, 3.0) and t.stamp_ns == 7
    assert np.allclose(frames.rotate(t.rotation_xyzw, (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0),
                       atol=1e-15)
    # The axis is in the joint frame: after the origin's quarter turn about z, a slide
    # along its x moves the child along the parent's y.
    p = Joint("p", "prismatic", "a", "b", (1.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2.0),
              (1.0, 0.0, 0.0))
    slid = joint_transform(p, 0.25)
    assert np.allclose(slid.translation, (1.0, 0.25, 0.0), atol=1e-15)
    assert slid.rotation_xyzw == frames.rpy_quaternion(0.0, 0.0, math.pi / 2.0)


def test_a_wheel_turn_moves_its_rollers_about_the_axle() -> None:
    # wheel -> roller composed by hand: the roller's origin turns about the axle (y).
    wheel = MODEL.transforms(0, ["wheel_fl"], [0.3])[0]
    roller = MODEL.transforms(0, ["wheel_fl_roller_0"], [0.0])[0]
    chained = frames.compose(wheel, roller)
    j = BY_NAME["wheel_fl_roller_0"]
    c, s = math.cos(0.3), math.sin(0.3)
    x, y, z = j.xyz
    turned = (c * x + s * z, y, -s * x + c * z)
    hub = BY_NAME["wheel_fl"].xyz
    assert np.allclose(chained.translation, np.add(hub, turned), atol=1e-15)


def _pybullet_link_frames(positions: dict[str, float], tmp: Path) -> dict[str, tuple]:
    """Each link's frame in the base frame, from PyBullet's forward kinematics."""
    client = pb.connect(pb.DIRECT)
    try:
        path = tmp / "physics.urdf"
        path.write_text(build_urdf(CFG, frame_links=False))
        body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client,
                           flags=pb.URDF_USE_INERTIA_FROM_FILE)
        out = {}
        names = {}
        for i in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, i, physicsClientId=client)
            names[i] = (info[1].decode(), info[12].decode())
            pb.resetJointState(body, i, positions.get(info[1].decode(), 0.0),
                               physicsClientId=client)
        for i, (_, link) in names.items():
            state = pb.getLinkState(body, i, computeForwardKinematics=True,
                                    physicsClientId=client)
            out[link] = (state[4], state[5])
        return out
    finally:
        pb.disconnect(client)


def _world_frames(positions: dict[str, float]) -> dict[str, frames.Transform]:
    """Every link in base_link by composing the joints by hand, parents first."""
    poses = {frames.BASE_LINK: frames.Transform("base", frames.BASE_LINK, 0, (0.0, 0.0, 0.0),
                                                (0.0, 0.0, 0.0, 1.0))}
    pending = list(JOINTS)
    while pending:
        j = pending.pop(0)
        if j.parent not in poses:
            pending.append(j)
            continue
        local = (joint_transform(j, positions.get(j.name, 0.0)) if j.kind != "fixed" else
                 frames.static_transforms(0, [frames.FixedFrame(j.parent, j.child, j.xyz,
                                                                j.rpy)])[0])
        poses[j.child] = frames.compose(poses[j.parent], local)
    return poses


def test_composed_chains_match_pybullet_link_frames(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    positions = {j.name: float(rng.uniform(-1.5, 1.5)) for j in MODEL.joints}
    bullet = _pybullet_link_frames(positions, tmp_path)
    ours = _world_frames(positions)
    # PyBullet's base frame is base_link's inertial frame, at its origin unrotated.
    assert len(bullet) == len(JOINTS) - 3  # the frame-only links are not loaded
    for link, (position, orientation) in bullet.items():
        assert np.allclose(ours[link].translation, position, atol=1e-6), link
        assert _same_rotation(ours[link].rotation_xyzw, tuple(orientation), 1e-6), link


def test_bad_input_is_one_frame_error() -> None:
    with pytest.raises(frames.FrameError, match="no moving joint"):
        MODEL.transforms(0, ["left_arm_base"], [0.0])
    with pytest.raises(frames.FrameError, match="not finite"):
        MODEL.transforms(0, ["wheel_fl"], [math.nan])
    with pytest.raises(frames.FrameError, match="2 joint names but 1"):
        MODEL.transforms(0, ["wheel_fl", "wheel_fr"], [0.0])
    with pytest.raises(frames.FrameError, match="not XML"):
        parse_joints("<robot")
    with pytest.raises(frames.FrameError, match="zero axis"):
        parse_joints('<robot><joint name="j" type="revolute"><parent link="a"/>'
                     '<child link="b"/><axis xyz="0 0 0"/></joint></robot>')
    with pytest.raises(frames.FrameError, match="floating"):
        parse_joints('<robot><joint name="j" type="floating"><parent link="a"/>'
                     '<child link="b"/></joint></robot>')
    with pytest.raises(frames.FrameError, match="three finite"):
        parse_joints('<robot><joint name="j" type="fixed"><parent link="a"/>'
                     '<child link="b"/><origin xyz="0 nan 0"/></joint></robot>')


_CONTINUOUS = [j.name for j in MODEL.joints if j.kind == "continuous"]


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(_CONTINUOUS), st.floats(-50.0, 50.0),
       st.integers(-3, 3))
def test_unit_quaternions_and_continuous_joints_repeat_every_turn(
        name: str, q: float, turns: int) -> None:
    a = MODEL.transforms(0, [name], [q])[0]
    b = MODEL.transforms(0, [name], [q + 2.0 * math.pi * turns])[0]
    assert math.isclose(float(np.linalg.norm(a.rotation_xyzw)), 1.0, abs_tol=1e-12)
    assert a.translation == b.translation
    assert _same_rotation(a.rotation_xyzw, b.rotation_xyzw, 1e-9)
