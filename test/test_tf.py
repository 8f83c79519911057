"""omni_humanoid_ros.tf: TFMessage bytes from the odometry, and the tf2_msgs-or-not branch."""

from __future__ import annotations

import math
import sys
import types
from typing import Any

import numpy as np
import pytest
from frame_checks import TYPESTORE, frame_ids, urdf_links

from omni_humanoid_core import frames
from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_ros import cdr, tf
from omni_humanoid_ros.conversions import planar_odometry_bytes
from omni_humanoid_sim.robot_model import build_urdf

CFG = load_robot_config()
TF = "tf2_msgs/msg/TFMessage"


def _decode(data: bytes) -> Any:
    return TYPESTORE.deserialize_cdr(data, TF)


def test_estimate_tf_decodes_with_the_jazzy_typestore() -> None:
    odom = planar_odometry_bytes(1_500_000_000, (1.0, -0.5, 0.75), (0.1, 0.0, 0.2),
                                 (0.0,) * 36, (0.0,) * 36)
    msg = _decode(tf.estimate_tf_bytes(odom, 0.11))
    first, second = msg.transforms
    assert (first.header.frame_id, first.child_frame_id) == ("odom", "base_footprint")
    assert (first.header.stamp.sec, first.header.stamp.nanosec) == (1, 500_000_000)
    assert (first.transform.translation.x, first.transform.translation.y) == (1.0, -0.5)
    assert first.transform.rotation.z == pytest.approx(math.sin(0.375), abs=1e-15)
    assert (second.header.frame_id, second.child_frame_id) == ("base_footprint", "base_link")
    assert second.transform.translation.z == 0.11
    # The project's decoder reads back what it wrote.
    assert cdr.decode_tf_message(tf.estimate_tf_bytes(odom, 0.11))[1].translation == (
        0.0, 0.0, 0.11)


def test_truth_tf_carries_the_tilt() -> None:
    q = frames.rpy_quaternion(0.02, -0.01, 1.0)
    truth = cdr.encode_odometry(cdr.OdometryData(
        7, "odom", "base_link", (2.0, 3.0, 0.1103, *q), (0.0,) * 36, (0.0,) * 6, (0.0,) * 36))
    msg = _decode(tf.truth_tf_bytes(truth, 0.11))
    names = [(t.header.frame_id, t.child_frame_id) for t in msg.transforms]
    assert names == [("world", "ground_truth/base_footprint"),
                     ("ground_truth/base_footprint", "ground_truth/base_link")]
    r = msg.transforms[1].transform.rotation
    assert (r.x, r.y, r.z, r.w) == pytest.approx(frames.rpy_quaternion(0.02, -0.01, 0.0),
                                                 abs=1e-12)


def test_bad_odometry_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="CDR"):
        tf.estimate_tf_bytes(b"\x00\x01\x00\x00\x01", 0.11)
    nan = cdr.encode_odometry(cdr.OdometryData(
        0, "odom", "base_link", (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (0.0,) * 36,
        (0.0,) * 6, (0.0,) * 36))
    with pytest.raises(ValueError, match="x_m"):
        tf.estimate_tf_bytes(nan, 0.11)


def test_joint_tf_has_every_moving_joint_at_its_position() -> None:
    joints = JointFrames.from_urdf(build_urdf(CFG))
    names = tuple(j.name for j in joints.joints)
    positions = tuple(0.01 * k for k in range(len(names)))
    states = cdr.encode_joint_state(cdr.JointStateData(2_000_000_007, names, positions))
    msg = _decode(tf.joint_tf_bytes(states, joints))
    assert len(msg.transforms) == len(names) == 51
    for t, j, q in zip(msg.transforms, joints.joints, positions, strict=True):
        assert (t.header.frame_id, t.child_frame_id) == (j.parent, j.child)
        assert (t.header.stamp.sec, t.header.stamp.nanosec) == (2, 7)
        r = t.transform.rotation
        assert (r.x, r.y, r.z, r.w) == pytest.approx(
            joints.transforms(0, [j.name], [q])[0].rotation_xyzw, abs=1e-15)
    # Every child is a URDF link; a name the URDF lacks is one ValueError.
    assert {t.child_frame_id for t in msg.transforms} <= urdf_links(build_urdf(CFG))
    bad = cdr.encode_joint_state(cdr.JointStateData(0, ("left_arm",), (0.0,)))
    with pytest.raises(ValueError, match="no moving joint"):
        tf.joint_tf_bytes(bad, joints)


def test_static_tf_is_world_odom_and_the_fixed_frames() -> None:
    msg = _decode(tf.static_tf_bytes(0, CFG))
    pairs = [(t.header.frame_id, t.child_frame_id) for t in msg.transforms]
    assert pairs == [("world", "odom"), ("base_link", "imu_link"),
                     ("trunk_link", "left_arm_base_link"), ("trunk_link", "right_arm_base_link")]
    left = msg.transforms[2].transform.translation
    assert (left.x, left.y, left.z) == (0.0, CFG.trunk.shoulder_offset_y_m,
                                        CFG.trunk.shoulder_height_m)
    # Every child is a link of the URDF but the documented odom.
    assert {c for _, c in pairs} - urdf_links(build_urdf(CFG)) == {"odom"}


class _FakeNode:
    def __init__(self) -> None:
        self.created: list[tuple[str, Any]] = []

    def create_publisher(self, cls: Any, name: str, qos: Any) -> Any:
        sent: list[bytes] = []
        self.created.append((name, qos))
        return types.SimpleNamespace(publish=sent.append, sent=sent)


def test_without_tf2_msgs_nothing_is_published(monkeypatch: pytest.MonkeyPatch) -> None:
    # None in sys.modules makes the import raise ImportError, as on the pip-only install.
    monkeypatch.setitem(sys.modules, "tf2_msgs", None)
    monkeypatch.setitem(sys.modules, "tf2_msgs.msg", None)
    assert tf.tf_message_class() is None
    node = _FakeNode()
    pub = tf.TfPublisher(node, static=True)
    assert not pub.enabled and node.created == []
    pub.publish(b"x")
    pub.publish_static(b"x")  # no-ops


def test_with_tf2_msgs_tf_and_static_are_published(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = types.SimpleNamespace(TFMessage=type("TFMessage", (), {}))
    monkeypatch.setitem(sys.modules, "tf2_msgs", types.SimpleNamespace(msg=fake))
    monkeypatch.setitem(sys.modules, "tf2_msgs.msg", fake)
    assert tf.tf_message_class() is fake.TFMessage
    node = _FakeNode()
    pub = tf.TfPublisher(node, static=True)
    assert pub.enabled
    (tf_name, tf_qos), (static_name, static_qos) = node.created
    assert (tf_name, static_name) == ("/tf", "/tf_static")
    assert static_qos.durability.name == "TRANSIENT_LOCAL" and static_qos.depth == 1
    assert tf_qos.durability.name == "VOLATILE"
    data = tf.static_tf_bytes(0, CFG)
    pub.publish_static(data)
    pub.publish(b"tf")
    assert pub._static.sent == [data] and pub._tf.sent == [b"tf"]


def test_frame_ids_finds_every_frame_of_a_message() -> None:
    point = TYPESTORE.types["geometry_msgs/msg/PointStamped"]
    header = TYPESTORE.types["std_msgs/msg/Header"]
    time = TYPESTORE.types["builtin_interfaces/msg/Time"]
    vec = TYPESTORE.types["geometry_msgs/msg/Point"]
    msg = point(header=header(stamp=time(sec=0, nanosec=0), frame_id="left_arm"),
                point=vec(x=0.0, y=0.0, z=0.0))
    assert list(frame_ids(msg)) == ["left_arm"]
    assert "left_arm" not in urdf_links() | set(frames.DOCUMENTED_FRAMES)
    decoded = _decode(tf.static_tf_bytes(0, CFG))
    assert set(frame_ids(decoded)) == {"world", "odom", "base_link", "imu_link", "trunk_link",
                                       "left_arm_base_link", "right_arm_base_link"}
    assert np.isfinite(decoded.transforms[0].transform.rotation.w)
