"""The fast CDR codecs (omni_humanoid_ros.cdr) against rclpy's own serializer."""

from __future__ import annotations

import contextlib
from typing import Any

import pytest
from geometry_msgs.msg import AccelStamped, TwistStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from omni_humanoid_ros import cdr
from omni_humanoid_ros.conversions import ns_to_stamp

floats = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.integers(0, 2**31 * 1_000_000_000 - 1)
names = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=12)


def _stamped(msg: Any, stamp_ns: int, frame: str) -> Any:
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame
    return msg


@settings(max_examples=150, deadline=None)
@given(stamp=stamps, frame=names, data=st.data())
def test_joint_state_round_trips_both_ways(stamp: int, frame: str, data: st.DataObject) -> None:
    n = data.draw(st.integers(0, 12))
    joint_names = tuple(data.draw(st.lists(names, min_size=n, max_size=n)))
    arrays = [tuple(data.draw(st.lists(floats, min_size=k, max_size=k)))
              for k in (data.draw(st.sampled_from([0, n])) for _ in range(3))]
    msg = _stamped(JointState(name=list(joint_names), position=list(arrays[0]),
                              velocity=list(arrays[1]), effort=list(arrays[2])), stamp, frame)
    decoded = cdr.decode_joint_state(serialize_message(msg))
    assert decoded == cdr.JointStateData(stamp, joint_names, *arrays, frame)
    assert deserialize_message(cdr.encode_joint_state(decoded), JointState) == msg


@settings(max_examples=100, deadline=None)
@given(stamp=stamps, frame=names, child=names, values=st.lists(floats, min_size=85, max_size=85))
def test_odometry_round_trips_both_ways(stamp: int, frame: str, child: str,
                                        values: list[float]) -> None:
    msg = _stamped(Odometry(child_frame_id=child), stamp, frame)
    p, t = msg.pose, msg.twist
    (p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.x,
     p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w) = values[:7]
    p.covariance = values[7:43]
    (t.twist.linear.x, t.twist.linear.y, t.twist.linear.z, t.twist.angular.x,
     t.twist.angular.y, t.twist.angular.z) = values[43:49]
    t.covariance = values[49:85]
    decoded = cdr.decode_odometry(serialize_message(msg))
    assert decoded == cdr.OdometryData(stamp, frame, child, tuple(values[:7]),
                                       tuple(values[7:43]), tuple(values[43:49]),
                                       tuple(values[49:85]))
    assert deserialize_message(cdr.encode_odometry(decoded), Odometry) == msg


@settings(max_examples=100, deadline=None)
@given(stamp=stamps, frame=names, values=st.lists(floats, min_size=37, max_size=37))
def test_imu_round_trips_both_ways(stamp: int, frame: str, values: list[float]) -> None:
    msg = _stamped(Imu(), stamp, frame)
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    o.x, o.y, o.z, o.w = values[:4]
    msg.orientation_covariance = values[4:13]
    w.x, w.y, w.z = values[13:16]
    msg.angular_velocity_covariance = values[16:25]
    a.x, a.y, a.z = values[25:28]
    msg.linear_acceleration_covariance = values[28:37]
    decoded = cdr.decode_imu(serialize_message(msg))
    assert decoded == cdr.ImuData(stamp, frame, tuple(values[:4]), tuple(values[4:13]),
                                  tuple(values[13:16]), tuple(values[16:25]),
                                  tuple(values[25:28]), tuple(values[28:37]))
    assert deserialize_message(cdr.encode_imu(decoded), Imu) == msg


@pytest.mark.parametrize(("cls", "field"), [(AccelStamped, "accel"), (TwistStamped, "twist")])
@settings(max_examples=50, deadline=None)
@given(stamp=stamps, frame=names, values=st.lists(floats, min_size=6, max_size=6))
def test_accel_and_twist_round_trip(cls: type, field: str, stamp: int, frame: str,
                                    values: list[float]) -> None:
    msg = _stamped(cls(), stamp, frame)
    vec = getattr(msg, field)
    vec.linear.x, vec.linear.y, vec.linear.z, vec.angular.x, vec.angular.y, vec.angular.z = values
    assert cdr.decode_vector6(serialize_message(msg)) == cdr.Vector6Data(stamp, frame,
                                                                         tuple(values))
    assert deserialize_message(cdr.encode_vector6(stamp, frame, values), cls) == msg
    assert cdr.header_stamp_ns(serialize_message(msg)) == stamp


def test_clock_and_bad_input() -> None:
    raw = cdr.encode_clock(12_345_678_901)
    assert deserialize_message(raw, Clock).clock == ns_to_stamp(12_345_678_901)
    assert cdr.header_stamp_ns(raw) == 12_345_678_901
    with pytest.raises(ValueError, match="CDR"):
        cdr.decode_odometry(b"\x07\x07")
    with pytest.raises(ValueError, match="6 values"):
        cdr.encode_vector6(0, "odom", [1.0])


_ODOMETRY = cdr.OdometryData(7_000_000_123, "odom", "base_link", tuple(range(7)),
                             tuple(range(36)), tuple(range(6)), tuple(range(36)))
_ENCODED = {
    "joint_state": (cdr.decode_joint_state, cdr.encode_joint_state(cdr.JointStateData(
        5_000_000_000, ("front_left", "rear_right"), (1.0, 2.0), (3.0,), (), "base"))),
    "odometry": (cdr.decode_odometry, cdr.encode_odometry(_ODOMETRY)),
    "vector6": (cdr.decode_vector6, cdr.encode_vector6(9, "base_link", [1, 2, 3, 4, 5, 6])),
    "header": (cdr.header_stamp_ns, cdr.encode_clock(12_345)),
}


@pytest.mark.parametrize("kind", sorted(_ENCODED))
def test_a_buffer_cut_short_raises_value_error_or_decodes_the_same(kind: str) -> None:
    # A raw subscription passes on whatever a publisher sent; the nodes catch ValueError
    # only, so a truncated buffer must raise that (struct.error would end the node).
    decode, data = _ENCODED[kind]
    whole = decode(data)
    for cut in range(len(data)):
        with contextlib.suppress(ValueError):
            assert decode(data[:cut]) == whole


def test_a_string_longer_than_its_buffer_is_refused() -> None:
    data = bytearray(cdr.encode_vector6(9, "base_link", [1, 2, 3, 4, 5, 6]))
    data[12:16] = (1000).to_bytes(4, "little")  # the frame_id's length
    with pytest.raises(ValueError, match="string of length 1000"):
        cdr.decode_vector6(bytes(data))
