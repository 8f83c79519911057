"""Test support for the recorder: known messages for every topic, and a publisher process.

``make_message(topic, index)`` builds a deterministic message of the topic's type whose index
can be read back (``index_of``); ``assert_same`` compares a decoded message (mcap_ros2 or
rosbags object) field by field with the rclpy original.

Run as a script, this module is a publisher node driven by lines on stdin:

* ``wait [TOPIC...]``: block until the topics (default: all) have a matched subscription,
  wait ``DISCOVERY_SETTLE_S`` more, then print ``ready``.
* ``publish TOPIC START COUNT``: publish messages START..START+COUNT-1, print ``done``.
* ``quit``: exit.

Reliable topics are published with KEEP_ALL history so a burst is never dropped on the
publisher side.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from typing import Any

from omni_humanoid_ros.topics import ALL_TOPICS, Topic, message_class

#: Wait after the publisher side has matched, for the subscriber side to match too (s).
DISCOVERY_SETTLE_S = 1.0
#: Wheel joint names used in JointState messages.
WHEELS = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")


def _stamp(msg: Any, index: int) -> None:
    msg.header.stamp.sec = index
    msg.header.stamp.nanosec = 1000 * index + 7
    msg.header.frame_id = "odom"


def make_message(topic: Topic, index: int) -> Any:
    """A deterministic message of ``topic``'s type whose content depends on ``index``."""
    cls = message_class(topic.type)
    msg = cls()
    kind = topic.type.split("/")[-1]
    if kind == "Clock":
        msg.clock.sec = index
        msg.clock.nanosec = 1000 * index + 7
        return msg
    if kind == "String":
        msg.data = f"<robot index='{index}'/>"
        return msg
    if kind == "Twist":  # no header (/cmd_vel)
        msg.linear.x = 0.25 * index + 0.125
        msg.angular.z = -0.5
        return msg
    _stamp(msg, index)
    value = 0.25 * index + 0.125
    if kind == "Odometry":
        msg.child_frame_id = "base_link"
        msg.pose.pose.position.x = value
        msg.pose.pose.position.y = -value
        msg.pose.pose.orientation.z = math.sin(0.01 * index)
        msg.pose.pose.orientation.w = math.cos(0.01 * index)
        msg.pose.covariance[0] = value
        msg.twist.twist.linear.x = 2 * value
        msg.twist.twist.angular.z = -value
        msg.twist.covariance[35] = 3.5
    elif kind == "JointState":
        msg.name = list(WHEELS)
        msg.position = [value + k for k in range(4)]
        msg.velocity = [-value * k for k in range(4)]
        msg.effort = []
    elif kind == "Imu":
        msg.orientation.w = 1.0
        msg.orientation_covariance = [0.01 * k for k in range(9)]
        msg.angular_velocity.z = value
        msg.linear_acceleration.x = -value
        msg.linear_acceleration_covariance[8] = 0.5
    elif kind == "AccelStamped":
        msg.accel.linear.x = value
        msg.accel.angular.z = -value
    elif kind == "TwistStamped":
        msg.twist.linear.y = value
        msg.twist.angular.z = 0.5
    elif kind == "PointStamped":
        msg.point.x = value
        msg.point.y = 1.0 - value
    elif kind == "PoseStamped":
        msg.pose.position.x = value
        msg.pose.orientation.z = math.sin(0.01 * index)
        msg.pose.orientation.w = math.cos(0.01 * index)
    elif kind == "Path":
        pose_cls = message_class("geometry_msgs/msg/PoseStamped")
        for k in range(index % 5 + 1):
            pose = pose_cls()
            pose.header.frame_id = f"goal_{k}"
            pose.pose.position.x = value + k
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
    elif kind == "MultiDOFJointTrajectory":
        point_cls = message_class("trajectory_msgs/msg/MultiDOFJointTrajectoryPoint")
        msg.joint_names = ["base_link"]
        for k in range(index % 3 + 1):
            point = point_cls()
            point.transforms = [message_class("geometry_msgs/msg/Transform")()]
            point.transforms[0].translation.x = value + k
            point.transforms[0].rotation.w = 1.0
            point.velocities = [message_class("geometry_msgs/msg/Twist")()]
            point.velocities[0].linear.y = -value
            point.accelerations = [message_class("geometry_msgs/msg/Twist")()]
            point.accelerations[0].angular.z = 0.5 * k
            point.time_from_start.nanosec = 20_000_000 * k
            msg.points.append(point)
    elif kind == "DiagnosticArray":
        status_cls = message_class("diagnostic_msgs/msg/DiagnosticStatus")
        pair_cls = message_class("diagnostic_msgs/msg/KeyValue")
        status = status_cls(level=bytes([index % 3]), name="position_loop", message="ok")
        status.values = [
            pair_cls(key="configured_rate_hz", value="50.0"),
            pair_cls(key="index", value=str(index)),
        ]
        msg.status = [status]
    else:
        raise ValueError(f"no test message for {topic.type}")
    return msg


def index_of(decoded: Any) -> int:
    """The index a message was made with (its header or clock seconds)."""
    if hasattr(decoded, "clock"):
        return int(decoded.clock.sec)
    if isinstance(getattr(decoded, "data", None), str):
        return int(decoded.data.split("'")[1])
    if not hasattr(decoded, "header"):  # a Twist: make_message's linear.x
        return round((decoded.linear.x - 0.125) / 0.25)
    return int(decoded.header.stamp.sec)


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return list(value)
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Sequence) and not isinstance(value, str):
        return [_plain(v) for v in value]
    return value


def assert_same(decoded: Any, original: Any, path: str = "msg") -> None:
    """Assert that ``decoded`` holds exactly the field values of the rclpy ``original``."""
    for name in original.get_fields_and_field_types():
        want = getattr(original, name)
        got = getattr(decoded, name)
        where = f"{path}.{name}"
        if hasattr(want, "get_fields_and_field_types"):
            assert_same(got, want, where)
        elif isinstance(want, list) and want and hasattr(want[0], "get_fields_and_field_types"):
            assert len(got) == len(want), where
            for k, (g, w) in enumerate(zip(got, want, strict=True)):
                assert_same(g, w, f"{where}[{k}]")
        else:
            got_plain, want_plain = _plain(got), _plain(want)
            if isinstance(got_plain, int) and isinstance(want_plain, list):
                got_plain = [got_plain]  # a `byte` field: an int in decoders, bytes in rclpy
            assert got_plain == want_plain, f"{where}: {got_plain!r} != {want_plain!r}"


def _publisher_qos(topic: Topic) -> Any:
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from omni_humanoid_ros.qos import profile_for

    offered = profile_for(topic.qos)
    if offered.reliability != ReliabilityPolicy.RELIABLE:
        return offered
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        depth=offered.depth,
        reliability=offered.reliability,
        durability=offered.durability,
    )


def main() -> int:
    """The stdin-driven publisher process."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node("recorder_test_publisher")
    topics = {t.name: t for t in ALL_TOPICS}
    pubs = {
        name: node.create_publisher(message_class(t.type), name, _publisher_qos(t))
        for name, t in topics.items()
    }
    try:
        for line in sys.stdin:
            words = line.split()
            if not words:
                continue
            if words[0] == "quit":
                break
            if words[0] == "wait":
                waited = [pubs[name] for name in words[1:]] or list(pubs.values())
                deadline = time.monotonic() + 50.0
                while any(p.get_subscription_count() < 1 for p in waited):
                    if time.monotonic() > deadline:
                        print("timeout", flush=True)
                        return 1
                    time.sleep(0.02)  # discovery has no event to await from rclpy
                # Discovery is asymmetric: this side can see the match before the
                # recorder's reader does, and best-effort samples sent in between are
                # dropped (seen: all of /clock, /imu, /encoders lost in 1 run of 5).
                time.sleep(DISCOVERY_SETTLE_S)
                print("ready", flush=True)
            elif words[0] == "publish":
                name, start, count = words[1], int(words[2]), int(words[3])
                for index in range(start, start + count):
                    pubs[name].publish(make_message(topics[name], index))
                    if index % 50 == 49:
                        time.sleep(0.002)  # pace best-effort bursts a little
                print("done", flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
