"""Message <-> array conversions shared by the nodes (the "unpack" and "pack" of a callback).

Frames follow REP-105: poses in ``odom``; an Odometry twist is in its child frame
(``base_link``) and is rotated into ``odom`` here with the message's own yaw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, Quaternion, TwistStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from omni_humanoid_control.core import kinematics
from omni_humanoid_control.core.checks import FloatArray
from omni_humanoid_control.core.kinematics import rotate_body_to_world


def stamp_to_s(stamp: Time) -> float:
    """A header stamp in seconds (any object with ``sec`` and ``nanosec``: rclpy or mcap)."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def s_to_stamp(seconds: float) -> Time:
    """Seconds to a ``builtin_interfaces/Time``."""
    nanos = round(seconds * 1e9)
    return Time(sec=nanos // 1_000_000_000, nanosec=nanos % 1_000_000_000)


def yaw_from_quaternion(q: Quaternion) -> float:
    """Yaw (rad, about +z) of a quaternion message."""
    return float(kinematics.yaw_from_quaternion(q.x, q.y, q.z, q.w))


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """The quaternion of a pure rotation about +z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def odometry_pose(msg: Odometry) -> FloatArray:
    """(x, y, yaw) in odom."""
    p = msg.pose.pose
    return np.array([p.position.x, p.position.y, yaw_from_quaternion(p.orientation)])


def odometry_world_velocity(msg: Odometry) -> FloatArray:
    """(vx, vy, wz) in odom, from the base_link twist and the message's yaw."""
    t = msg.twist.twist
    body = np.array([t.linear.x, t.linear.y, t.angular.z])
    return rotate_body_to_world(body, yaw_from_quaternion(msg.pose.pose.orientation))


def joint_values(
    msg: JointState, names: Sequence[str], field_name: str = "position"
) -> FloatArray:
    """The ``field_name`` values of ``names``, in that order.

    Raises:
        ValueError: a name is missing, the field's length differs from ``msg.name``, or
            a value is not finite.
    """
    values = list(getattr(msg, field_name))
    if len(values) != len(msg.name):
        raise ValueError(
            f"JointState has {len(msg.name)} names but {len(values)} {field_name} values")
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [n for n in names if n not in index]
    if missing:
        raise ValueError(f"JointState lacks joints {missing}")
    out = np.array([values[index[n]] for n in names], dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"JointState {field_name} has non-finite values: {out}")
    return out


def twist_stamped(stamp: Time, frame_id: str, vector: FloatArray) -> TwistStamped:
    """A TwistStamped of (vx, vy, wz)."""
    msg = TwistStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    msg.twist.linear.x, msg.twist.linear.y = float(vector[0]), float(vector[1])
    msg.twist.angular.z = float(vector[2])
    return msg


def accel_stamped(stamp: Time, frame_id: str, vector: FloatArray) -> AccelStamped:
    """An AccelStamped of (ax, ay, alpha_z)."""
    msg = AccelStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    msg.accel.linear.x, msg.accel.linear.y = float(vector[0]), float(vector[1])
    msg.accel.angular.z = float(vector[2])
    return msg


def accel_vector(msg: AccelStamped) -> FloatArray:
    """(ax, ay, alpha_z) of an AccelStamped."""
    a = msg.accel
    return np.array([a.linear.x, a.linear.y, a.angular.z])
