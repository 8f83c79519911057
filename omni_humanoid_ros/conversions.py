"""Message <-> array conversions shared by the nodes (the "unpack" and "pack" of a callback).

The 250 Hz paths carry raw CDR (:mod:`omni_humanoid_ros.cdr`): the ``decode_*`` functions
take the bytes of a message and return its stamp (ns) and the checked arrays a node needs,
or None for a message to drop; the ``*_bytes`` functions pack arrays into messages. The
few low-rate paths use message objects (:func:`joint_values`, :func:`quaternion_from_yaw`).

Frames follow REP-105: poses in ``odom``; an Odometry twist is in its child frame
(``base_link``) and is rotated into ``odom`` here with the message's own yaw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion
from sensor_msgs.msg import JointState

from omni_humanoid_core import kinematics
from omni_humanoid_core.checks import FloatArray, all_finite
from omni_humanoid_ros import cdr

WORLD_FRAME = "odom"
BODY_FRAME = "base_link"

#: A vector the packers take: a sequence or a numpy array of floats.
Floats = Sequence[float] | FloatArray


def stamp_to_s(stamp: Time) -> float:
    """A header stamp in seconds (any object with ``sec`` and ``nanosec``: rclpy or mcap)."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def stamp_to_ns(stamp: Time) -> int:
    """A header stamp in integer nanoseconds (exact: ticks are compared on this)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(nanoseconds: int) -> Time:
    """Integer nanoseconds to a ``builtin_interfaces/Time``."""
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def yaw_from_quaternion(q: Quaternion) -> float:
    """Yaw (rad, about +z) of a quaternion message."""
    return float(kinematics.yaw_from_quaternion(q.x, q.y, q.z, q.w))


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """The quaternion of a pure rotation about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def named_values(names: Sequence[str], values: Sequence[float], wanted: Sequence[str],
                 what: str = "position") -> FloatArray:
    """The ``values`` of the ``wanted`` names, in that order.

    Raises:
        ValueError: a name is missing, the values' length differs from the names', or a
            value is not finite.
    """
    if len(values) != len(names):
        raise ValueError(f"JointState has {len(names)} names but {len(values)} {what} values")
    index = {n: i for i, n in enumerate(names)}
    missing = [n for n in wanted if n not in index]
    if missing:
        raise ValueError(f"JointState lacks joints {missing}")
    out = np.array([values[index[n]] for n in wanted], dtype=np.float64)
    if not all_finite(out):
        raise ValueError(f"JointState {what} has non-finite values: {out}")
    return out


def joint_values(msg: JointState, names: Sequence[str], field_name: str = "position"
                 ) -> FloatArray:
    """The ``field_name`` values of ``names`` of a JointState object (see named_values)."""
    return named_values(list(msg.name), list(getattr(msg, field_name)), names, field_name)


def odometry_pose(odom: cdr.OdometryData) -> FloatArray:
    """(x, y, yaw) in odom."""
    x, y, _z, qx, qy, qz, qw = odom.pose
    return np.array([x, y, float(kinematics.yaw_from_quaternion(qx, qy, qz, qw))])


def odometry_world_velocity(odom: cdr.OdometryData, yaw: float) -> FloatArray:
    """(vx, vy, wz) in odom, from the base_link twist and the message's yaw."""
    vx, vy, _vz, _wx, _wy, wz = odom.twist
    return kinematics.rotate_body_to_world(np.array([vx, vy, wz]), yaw)


def decode_pose(data: bytes) -> tuple[int, FloatArray] | None:
    """(stamp ns, (x, y, yaw)) of an Odometry, or None if not finite."""
    odom = cdr.decode_odometry(data)
    pose = odometry_pose(odom)
    return (odom.stamp_ns, pose) if all_finite(pose) else None


def decode_pose_velocity(data: bytes) -> tuple[int, tuple[FloatArray, FloatArray]] | None:
    """(stamp ns, ((x, y, yaw), (vx, vy, wz) in odom)) of an Odometry, or None if not finite."""
    odom = cdr.decode_odometry(data)
    pose = odometry_pose(odom)
    velocity = odometry_world_velocity(odom, float(pose[2]))
    return (odom.stamp_ns, (pose, velocity)) if all_finite(pose, velocity) else None


def decode_planar(data: bytes) -> tuple[int, FloatArray] | None:
    """(stamp ns, (x, y, angular z)) of an AccelStamped or TwistStamped, or None if not finite."""
    msg = cdr.decode_vector6(data)
    value = np.array([msg.values[0], msg.values[1], msg.values[5]])
    return (msg.stamp_ns, value) if all_finite(value) else None


def planar_bytes(stamp_ns: int, vector: Floats, frame_id: str = WORLD_FRAME) -> bytes:
    """An AccelStamped or TwistStamped of (x, y, angular z)."""
    return cdr.encode_vector6(stamp_ns, frame_id,
                              (float(vector[0]), float(vector[1]), 0.0, 0.0, 0.0,
                               float(vector[2])))


def joint_state_bytes(stamp_ns: int, names: Sequence[str], *,
                      position: Floats = (), velocity: Floats = ()) -> bytes:
    """A JointState of ``names`` with the given arrays (empty ones are left empty)."""
    return cdr.encode_joint_state(cdr.JointStateData(
        stamp_ns, tuple(names), tuple(float(v) for v in position),
        tuple(float(v) for v in velocity)))


def planar_covariance(x: float, y: float, yaw: float, unknown: float) -> tuple[float, ...]:
    """A 6x6 row-major covariance (x, y, z, roll, pitch, yaw) of a planar estimate: the
    three given variances on the diagonal, ``unknown`` for z, roll and pitch."""
    cov = [0.0] * 36
    cov[0], cov[7], cov[35] = x, y, yaw
    cov[14] = cov[21] = cov[28] = unknown
    return tuple(cov)


def planar_odometry_bytes(stamp_ns: int, pose: Floats, twist_body: Floats,
                          pose_covariance: Sequence[float],
                          twist_covariance: Sequence[float],
                          child_frame_id: str = BODY_FRAME) -> bytes:
    """A planar Odometry ``odom`` -> ``child_frame_id`` (``base_link``, or for /odom
    ``base_footprint``): pose (x, y, yaw) in odom, twist (vx, vy, wz) in the child (REP-105)."""
    yaw = float(pose[2])
    vx, vy, wz = (float(v) for v in twist_body)
    return cdr.encode_odometry(cdr.OdometryData(
        stamp_ns, WORLD_FRAME, child_frame_id,
        (float(pose[0]), float(pose[1]), 0.0, 0.0, 0.0, math.sin(yaw / 2.0),
         math.cos(yaw / 2.0)),
        tuple(pose_covariance), (vx, vy, 0.0, 0.0, 0.0, wz), tuple(twist_covariance)))
