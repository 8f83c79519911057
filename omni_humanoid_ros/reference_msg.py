"""The segment reference on /cascade/reference: a MultiDOFJointTrajectory of the base.

One virtual joint (``base_link`` in ``odom``); per point the pose, velocity and
acceleration (an acceleration is a Twist in this message), ``time_from_start`` from the
header stamp. A low-rate path (10 Hz), so it uses rclpy's serialisation; it lives apart
from :mod:`omni_humanoid_ros.conversions`, which the bag tools use without rclpy.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Transform, Twist
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from omni_humanoid_core.checks import all_finite
from omni_humanoid_core.reference import ReferenceSamples, ReferenceState
from omni_humanoid_ros.conversions import (
    BODY_FRAME,
    WORLD_FRAME,
    ns_to_stamp,
    quaternion_from_yaw,
    stamp_to_ns,
    yaw_from_quaternion,
)


def reference_bytes(stamp_ns: int, samples: ReferenceSamples) -> bytes:
    """The serialised reference message of ``samples``, stamped ``stamp_ns``."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = [BODY_FRAME]
    spacing_ns = round(samples.spacing_s * 1e9)
    for k, state in enumerate(samples.states):
        transform = Transform()
        transform.translation.x, transform.translation.y = map(float, state.pose[:2])
        transform.rotation = quaternion_from_yaw(float(state.pose[2]))
        velocity, acceleration = Twist(), Twist()  # an acceleration is a Twist here
        for twist, vector in ((velocity, state.velocity), (acceleration, state.acceleration)):
            twist.linear.x, twist.linear.y = map(float, vector[:2])
            twist.angular.z = float(vector[2])
        point = MultiDOFJointTrajectoryPoint(
            transforms=[transform], velocities=[velocity], accelerations=[acceleration])
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(k * spacing_ns,
                                                                          10**9)
        msg.points.append(point)
    return bytes(serialize_message(msg))


def decode_reference(data: bytes) -> tuple[int, ReferenceSamples] | None:
    """(stamp ns, samples) of a reference published by :func:`reference_bytes`; None if a
    value is not finite. ValueError for another layout."""
    try:
        msg = deserialize_message(data, MultiDOFJointTrajectory)
    except RuntimeError as exc:  # rclpy's RMWError, e.g. for a buffer cut short
        raise ValueError(f"not a MultiDOFJointTrajectory: {exc}") from None
    points = msg.points
    if not points or any(len(p.transforms) != 1 or len(p.velocities) != 1
                         or len(p.accelerations) != 1 for p in points):
        raise ValueError("a reference needs points of one transform, velocity and acceleration")
    offsets = [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in points]
    # One point (the PID's): its spacing is not in the message, and only k = 0 exists.
    spacing_ns = offsets[1] - offsets[0] if len(points) > 1 else 1
    if spacing_ns <= 0 or offsets != [k * spacing_ns for k in range(len(points))]:
        raise ValueError(f"reference points must be evenly spaced from 0, got {offsets}")
    states = []
    for p in points:
        t, v, a = p.transforms[0], p.velocities[0], p.accelerations[0]
        values = np.array([t.translation.x, t.translation.y, yaw_from_quaternion(t.rotation),
                           v.linear.x, v.linear.y, v.angular.z,
                           a.linear.x, a.linear.y, a.angular.z])
        if not all_finite(values):
            return None
        states.append(ReferenceState(values[0:3], values[3:6], values[6:9]))
    return stamp_to_ns(msg.header.stamp), ReferenceSamples(spacing_ns / 1e9, tuple(states))
