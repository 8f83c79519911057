"""/tf and /tf_static from the estimate and the truth: one code path for bags and DDS.

:func:`estimate_tf_bytes` and :func:`truth_tf_bytes` turn a serialized /observer/odom or
/sim/ground_truth (raw CDR) into a serialized ``tf2_msgs/TFMessage`` through
:mod:`omni_humanoid_core.frames`; :func:`static_tf_bytes` gives /tf_static (``world`` ->
``odom`` and the URDF's fixed frames), and :func:`joint_tf_bytes` the /tf of one
/joint_states: every moving joint's ``parent -> child`` (the role of robot_state_publisher,
through :mod:`omni_humanoid_core.joint_frames`). The recorder writes these into every bag. On DDS
they are published only where ``tf2_msgs`` is importable (a full ROS install):
:func:`tf_message_class` is None with the pip-only install, and :class:`TfPublisher`
then publishes nothing (docs/design.md "Frames and units").
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

from omni_humanoid_core import frames
from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_core.robot_config import RobotConfig
from omni_humanoid_ros import cdr


def transform_data(t: frames.Transform) -> cdr.TransformData:
    """A core :class:`~omni_humanoid_core.frames.Transform` as CDR fields."""
    return cdr.TransformData(t.stamp_ns, t.parent, t.child, t.translation, t.rotation_xyzw)


def tf_bytes(transforms: Sequence[frames.Transform]) -> bytes:
    """A serialized ``tf2_msgs/TFMessage`` holding ``transforms``."""
    return cdr.encode_tf_message([transform_data(t) for t in transforms])


def estimate_tf_bytes(odometry: bytes, base_height_m: float) -> bytes:
    """/tf of one /observer/odom: ``odom -> base_footprint -> base_link``.

    Raises:
        ValueError: a malformed buffer or a non-finite pose
            (:class:`~omni_humanoid_core.frames.FrameError`).
    """
    odom = cdr.decode_odometry(odometry)
    x, y = odom.pose[0], odom.pose[1]
    yaw = frames.quaternion_yaw(frames.unit_quaternion(odom.pose[3:7]))
    return tf_bytes(frames.estimate_transforms(odom.stamp_ns, x, y, yaw, base_height_m))


def truth_tf_bytes(odometry: bytes, base_height_m: float) -> bytes:
    """/tf of one /sim/ground_truth: ``world -> ground_truth/base_footprint -> .../base_link``.

    Raises:
        ValueError: as :func:`estimate_tf_bytes`.
    """
    odom = cdr.decode_odometry(odometry)
    return tf_bytes(frames.truth_transforms(odom.stamp_ns, odom.pose[0:3], odom.pose[3:7],
                                            base_height_m))


def joint_tf_bytes(joint_states: bytes, joints: JointFrames) -> bytes:
    """/tf of one /joint_states: each named joint's ``parent -> child`` at its position,
    stamped with the message's stamp.

    Raises:
        ValueError: a malformed buffer, a joint that is no moving joint of the URDF or a
            non-finite position (:class:`~omni_humanoid_core.frames.FrameError`).
    """
    msg = cdr.decode_joint_state(joint_states)
    return tf_bytes(joints.transforms(msg.stamp_ns, msg.name, msg.position))


def static_tf_bytes(stamp_ns: int, cfg: RobotConfig,
                    initial_pose: Sequence[float] = (0.0, 0.0, 0.0)) -> bytes:
    """/tf_static: ``world -> odom`` (the harness starts the plant and the observer at the
    same ``initial_pose``) and the URDF's fixed frames."""
    statics = [frames.world_to_odom(stamp_ns, initial_pose)]
    statics += frames.static_transforms(stamp_ns, frames.fixed_frames(cfg))
    return tf_bytes(statics)


def tf_message_class() -> Any | None:
    """``tf2_msgs.msg.TFMessage`` where it is importable, else None (the pip-only install)."""
    try:
        return importlib.import_module("tf2_msgs.msg").TFMessage
    except ImportError:
        return None


class TfPublisher:
    """Publishes serialized TFMessages on /tf and, transient local, /tf_static.

    With no ``tf2_msgs`` (:func:`tf_message_class` is None) it creates no publisher and
    :attr:`enabled` is False: every publish is a no-op.

    Args:
        node: an rclpy node.
        static: also create the /tf_static publisher.
    """

    def __init__(self, node: Any, *, static: bool = False) -> None:
        cls = tf_message_class()
        self.enabled = cls is not None
        self._tf: Any = None
        self._static: Any = None
        if cls is None:
            return
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        self._tf = node.create_publisher(cls, "/tf", QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE))
        if static:
            self._static = node.create_publisher(cls, "/tf_static", QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def publish(self, data: bytes) -> None:
        """Publish a serialized TFMessage on /tf (no-op when disabled)."""
        if self._tf is not None:
            self._tf.publish(data)

    def publish_static(self, data: bytes) -> None:
        """Publish a serialized TFMessage on /tf_static (no-op without it)."""
        if self._static is not None:
            self._static.publish(data)
