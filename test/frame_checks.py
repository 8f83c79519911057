"""Checks of a recorded run's frames, decoded with rosbags' standard Jazzy typestore.

Used by test_closed_loop.py on its lockstep bags: /tf and /tf_static decode as
tf2_msgs/TFMessage, every /tf agrees with the /observer/odom, /sim/ground_truth or
/joint_states it was built from, and every frame id in the bag is a URDF link or a
frame of docs/design.md.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from omni_humanoid_core import frames
from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_sim.robot_model import SHIPPED_URDF

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def messages(bag_dir: Path, topics: set[str] | None = None) -> Iterator[tuple[str, Any]]:
    """(topic, decoded message) of every message in log order (``topics``: only those)."""
    with AnyReader([bag_dir], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns):
            yield conn.topic, reader.deserialize(raw, conn.msgtype)


def _transform(t: Any) -> frames.Transform:
    tr, q = t.transform.translation, t.transform.rotation
    stamp = t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
    return frames.Transform(t.header.frame_id, t.child_frame_id, stamp,
                            (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def check_tf(bag_dir: Path) -> dict[str, int]:
    """Assert /tf matches the odometry to 1e-9 and /tf_static is as documented; returns the
    number of odometry messages matched per topic."""
    cfg = load_robot_config()
    height = frames.base_height_m(cfg)
    statics = [m for _, m in messages(bag_dir, {"/tf_static"})]
    assert len(statics) == 1, f"{len(statics)} /tf_static messages"
    got = {(t.header.frame_id, t.child_frame_id): _transform(t) for t in statics[0].transforms}
    want = [frames.world_to_odom(0, (0.0, 0.0, 0.0)),
            *frames.static_transforms(0, frames.fixed_frames(cfg))]
    assert set(got) == {(w.parent, w.child) for w in want}
    for w in want:
        g = got[(w.parent, w.child)]
        assert np.allclose(g.translation, w.translation, atol=1e-12), (w, g)
        assert np.allclose(g.rotation_xyzw, w.rotation_xyzw, atol=1e-12), (w, g)
    trees: dict[tuple[str, int], frames.Transform] = {}
    joint_tf: dict[int, list[frames.Transform]] = {}
    sources: dict[str, list[Any]] = {"/observer/odom": [], "/sim/ground_truth": [],
                                     "/joint_states": []}
    for topic, msg in messages(bag_dir, {"/tf", *sources}):
        if topic != "/tf":
            sources[topic].append(msg)
            continue
        if msg.transforms[0].header.frame_id not in (frames.ODOM, frames.WORLD):
            moved = [_transform(t) for t in msg.transforms]
            assert len({t.stamp_ns for t in moved}) == 1
            assert moved[0].stamp_ns not in joint_tf, "two joint /tf with one stamp"
            joint_tf[moved[0].stamp_ns] = moved
            continue
        first, second = (_transform(t) for t in msg.transforms)
        assert first.stamp_ns == second.stamp_ns
        trees[(first.parent, first.stamp_ns)] = frames.compose(first, second)
    matched = {}
    for topic, root, child in (("/observer/odom", frames.ODOM, frames.BASE_LINK),
                               ("/sim/ground_truth", frames.WORLD,
                                frames.TRUTH_PREFIX + frames.BASE_LINK)):
        assert sources[topic], f"no {topic} in the bag"
        for msg in sources[topic]:
            tree = trees[(root, _stamp_ns(msg))]
            assert tree.child == child
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            quat = (q.x, q.y, q.z, q.w)
            sign = math.copysign(1.0, float(np.dot(tree.rotation_xyzw, quat)))
            assert np.allclose(np.multiply(sign, tree.rotation_xyzw), quat, atol=1e-9, rtol=0)
            # The estimate is planar: base_link is base_height above the odometry's z = 0.
            z = p.z if root == frames.WORLD else p.z + height
            assert np.allclose(tree.translation, (p.x, p.y, z), atol=1e-9, rtol=0), (tree, p)
        matched[topic] = len(sources[topic])
    assert len(trees) == sum(matched.values())
    matched["/joint_states"] = check_joint_tf(sources["/joint_states"], joint_tf)
    return matched


def check_joint_tf(states: list[Any], joint_tf: dict[int, list[frames.Transform]]) -> int:
    """Assert each /joint_states has one /tf at its stamp holding every moving joint of the
    URDF, recomputed from the URDF to 1e-9; returns the number matched."""
    model = JointFrames.from_urdf(SHIPPED_URDF.read_text())
    moving = {(j.parent, j.child) for j in model.joints}
    assert states, "no /joint_states in the bag"
    for msg in states:
        got = joint_tf.pop(_stamp_ns(msg))
        assert {(t.parent, t.child) for t in got} == moving
        want = model.transforms(_stamp_ns(msg), list(msg.name), list(msg.position))
        for g, w in zip(got, want, strict=True):
            assert (g.parent, g.child) == (w.parent, w.child)
            assert np.allclose(g.translation, w.translation, atol=1e-9, rtol=0), (g, w)
            assert np.allclose(g.rotation_xyzw, w.rotation_xyzw, atol=1e-9, rtol=0), (g, w)
    assert not joint_tf, f"joint /tf without a /joint_states: {sorted(joint_tf)[:3]}"
    return len(states)


def urdf_links(text: str | None = None) -> set[str]:
    """Every link name of the URDF (the shipped file by default)."""
    root = ET.fromstring(SHIPPED_URDF.read_text() if text is None else text)
    return {link.get("name", "") for link in root.iter("link")}


def frame_ids(msg: Any) -> Iterator[str]:
    """Every non-empty frame id in a decoded message: headers (nested ones too),
    ``child_frame_id`` and the transforms of a TFMessage."""
    stack = [msg]
    while stack:
        value = stack.pop()
        if isinstance(value, list | tuple):
            stack.extend(value)
            continue
        if not hasattr(value, "__dataclass_fields__"):
            continue
        for name in value.__dataclass_fields__:
            field = getattr(value, name)
            if name in ("frame_id", "child_frame_id") and isinstance(field, str):
                if field:
                    yield field
            elif not isinstance(field, str | int | float | bytes | np.ndarray):
                stack.append(field)


def check_frame_ids(bag_dir: Path) -> dict[str, set[str]]:
    """Assert every frame id in the bag is a URDF link or a documented frame; returns the
    frame ids seen per topic."""
    allowed = urdf_links() | set(frames.DOCUMENTED_FRAMES)
    seen: dict[str, set[str]] = {}
    for topic, msg in messages(bag_dir):
        seen.setdefault(topic, set()).update(frame_ids(msg))
    bad = {topic: ids - allowed for topic, ids in seen.items() if ids - allowed}
    assert not bad, f"frame ids that are no URDF link nor documented frame: {bad}"
    return seen
