"""Fast CDR codecs of the messages on the 250 Hz paths (rclpy side, no message objects).

On this 2-core machine the stack's CPU goes mostly into crossing the Python/C boundary:
a typed take of an Odometry costs about 130 us with cold caches, building and publishing
one about 200 us, against about 25 us and 80 us for the raw bytes. The nodes on the 250 Hz
chain therefore subscribe with ``raw=True`` and publish bytes, and this module turns
those bytes into numbers and back with :mod:`struct`, for the few types they use:
``sensor_msgs/JointState``, ``nav_msgs/Odometry``, ``sensor_msgs/Imu``,
``geometry_msgs/AccelStamped`` and ``TwistStamped``, ``rosgraph_msgs/Clock``, and
``tf2_msgs/TFMessage`` (not installed with the pip-only ROS: the bags write it).

The encoding is ROS 2's CDR (XCDR1, the 4-byte encapsulation header, then the fields, each
primitive aligned to its size from the end of the header; strings and sequences carry a
uint32 length). Little-endian is written; both byte orders are read. ``test_cdr.py``
checks every codec against rclpy's own serializer on random messages.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any, NamedTuple

_LE = b"\x00\x01\x00\x00"  # CDR_LE encapsulation
_NS = 1_000_000_000


class _Reader:
    """Reads fields in order from a CDR buffer (after the encapsulation header)."""

    __slots__ = ("data", "end", "pos")

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise ValueError("not a CDR buffer")
        self.data = data
        self.end = "<" if data[1] == 1 else ">"
        self.pos = 4

    def _align(self, size: int) -> None:
        rem = (self.pos - 4) % size
        if rem:
            self.pos += size - rem

    def _unpack(self, fields: str, size: int) -> tuple[Any, ...]:
        try:
            values = struct.unpack_from(self.end + fields, self.data, self.pos)
        except struct.error:  # raised for a buffer that ends too soon
            raise ValueError(f"CDR buffer of {len(self.data)} bytes ends inside a field "
                             f"at byte {self.pos}") from None
        self.pos += size
        return values

    def u32(self) -> int:
        self._align(4)
        (value,) = self._unpack("I", 4)
        return int(value)

    def stamp_ns(self) -> int:
        self._align(4)
        sec, nanosec = self._unpack("iI", 8)
        return int(sec) * _NS + int(nanosec)

    def string(self) -> str:
        length = self.u32()
        if not 0 < length <= len(self.data) - self.pos:  # the length counts the NUL
            raise ValueError(f"CDR string of length {length} at byte {self.pos} of "
                             f"{len(self.data)}")
        text = self.data[self.pos:self.pos + length - 1].decode()
        self.pos += length
        return text

    def doubles(self, count: int) -> tuple[float, ...]:
        if not count:
            return ()
        self._align(8)
        return self._unpack(f"{count}d", 8 * count)

    def double_seq(self) -> tuple[float, ...]:
        return self.doubles(self.u32())

    def header(self) -> tuple[int, str]:
        return self.stamp_ns(), self.string()


class _Writer:
    """Writes fields in order into a little-endian CDR buffer."""

    __slots__ = ("parts", "pos")

    def __init__(self) -> None:
        self.parts: list[bytes] = [_LE]
        self.pos = 0  # from the end of the encapsulation header

    def _align(self, size: int) -> None:
        rem = self.pos % size
        if rem:
            self.parts.append(b"\x00" * (size - rem))
            self.pos += size - rem

    def u32(self, value: int) -> None:
        self._align(4)
        self.parts.append(struct.pack("<I", value))
        self.pos += 4

    def stamp_ns(self, stamp_ns: int) -> None:
        self._align(4)
        self.parts.append(struct.pack("<iI", stamp_ns // _NS, stamp_ns % _NS))
        self.pos += 8

    def string(self, text: str) -> None:
        raw = text.encode() + b"\x00"
        self.u32(len(raw))
        self.parts.append(raw)
        self.pos += len(raw)

    def doubles(self, values: Sequence[float]) -> None:
        if not len(values):
            return
        self._align(8)
        self.parts.append(struct.pack(f"<{len(values)}d", *values))
        self.pos += 8 * len(values)

    def double_seq(self, values: Sequence[float]) -> None:
        self.u32(len(values))
        self.doubles(values)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        self.stamp_ns(stamp_ns)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def header_stamp_ns(data: bytes) -> int:
    """The header stamp (ns) of any stamped message, or the time of a Clock."""
    return _Reader(data).stamp_ns()


class JointStateData(NamedTuple):
    """sensor_msgs/JointState: stamp (ns), names and the three arrays (may be empty)."""

    stamp_ns: int
    name: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...] = ()
    effort: tuple[float, ...] = ()
    frame_id: str = ""


def decode_joint_state(data: bytes) -> JointStateData:
    """Decode a serialized sensor_msgs/JointState."""
    r = _Reader(data)
    stamp, frame = r.header()
    names = tuple(r.string() for _ in range(r.u32()))
    return JointStateData(stamp, names, r.double_seq(), r.double_seq(), r.double_seq(), frame)


def encode_joint_state(msg: JointStateData) -> bytes:
    """Serialize a sensor_msgs/JointState."""
    w = _Writer()
    w.header(msg.stamp_ns, msg.frame_id)
    w.u32(len(msg.name))
    for name in msg.name:
        w.string(name)
    w.double_seq(msg.position)
    w.double_seq(msg.velocity)
    w.double_seq(msg.effort)
    return w.bytes()


class OdometryData(NamedTuple):
    """nav_msgs/Odometry: pose = (x, y, z, qx, qy, qz, qw), twist = (vx, vy, vz, wx, wy, wz)."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    pose: tuple[float, ...]
    pose_covariance: tuple[float, ...]
    twist: tuple[float, ...]
    twist_covariance: tuple[float, ...]


def decode_odometry(data: bytes) -> OdometryData:
    """Decode a serialized nav_msgs/Odometry."""
    r = _Reader(data)
    stamp, frame = r.header()
    child = r.string()
    pose, pose_cov = r.doubles(7), r.doubles(36)
    twist, twist_cov = r.doubles(6), r.doubles(36)
    return OdometryData(stamp, frame, child, pose, pose_cov, twist, twist_cov)


def encode_odometry(msg: OdometryData) -> bytes:
    """Serialize a nav_msgs/Odometry."""
    w = _Writer()
    w.header(msg.stamp_ns, msg.frame_id)
    w.string(msg.child_frame_id)
    for values, size in ((msg.pose, 7), (msg.pose_covariance, 36), (msg.twist, 6),
                         (msg.twist_covariance, 36)):
        if len(values) != size:
            raise ValueError(f"Odometry field of {size} values has {len(values)}")
        w.doubles(values)
    return w.bytes()


class ImuData(NamedTuple):
    """sensor_msgs/Imu: orientation (x, y, z, w), rates and accelerations (x, y, z), each with
    its 9 covariance entries."""

    stamp_ns: int
    frame_id: str
    orientation: tuple[float, ...]
    orientation_covariance: tuple[float, ...]
    angular_velocity: tuple[float, ...]
    angular_velocity_covariance: tuple[float, ...]
    linear_acceleration: tuple[float, ...]
    linear_acceleration_covariance: tuple[float, ...]


def decode_imu(data: bytes) -> ImuData:
    """Decode a serialized sensor_msgs/Imu."""
    r = _Reader(data)
    stamp, frame = r.header()
    return ImuData(stamp, frame, r.doubles(4), r.doubles(9), r.doubles(3), r.doubles(9),
                   r.doubles(3), r.doubles(9))


def encode_imu(msg: ImuData) -> bytes:
    """Serialize a sensor_msgs/Imu."""
    w = _Writer()
    w.header(msg.stamp_ns, msg.frame_id)
    for values, size in ((msg.orientation, 4), (msg.orientation_covariance, 9),
                         (msg.angular_velocity, 3), (msg.angular_velocity_covariance, 9),
                         (msg.linear_acceleration, 3), (msg.linear_acceleration_covariance, 9)):
        if len(values) != size:
            raise ValueError(f"Imu field of {size} values has {len(values)}")
        w.doubles(values)
    return w.bytes()


class Vector6Data(NamedTuple):
    """geometry_msgs/AccelStamped or TwistStamped: (linear x, y, z, angular x, y, z)."""

    stamp_ns: int
    frame_id: str
    values: tuple[float, ...]


def decode_vector6(data: bytes) -> Vector6Data:
    """Decode a serialized AccelStamped or TwistStamped (the same layout)."""
    r = _Reader(data)
    stamp, frame = r.header()
    return Vector6Data(stamp, frame, r.doubles(6))


def encode_vector6(stamp_ns: int, frame_id: str, values: Sequence[float]) -> bytes:
    """Serialize an AccelStamped or TwistStamped from its six values."""
    if len(values) != 6:
        raise ValueError(f"an Accel or Twist has 6 values, got {len(values)}")
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.doubles(values)
    return w.bytes()


def encode_clock(stamp_ns: int) -> bytes:
    """Serialize a rosgraph_msgs/Clock."""
    w = _Writer()
    w.stamp_ns(stamp_ns)
    return w.bytes()


class TransformData(NamedTuple):
    """geometry_msgs/TransformStamped: translation (x, y, z) m, rotation (x, y, z, w)."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    translation: tuple[float, ...]
    rotation: tuple[float, ...]


def encode_tf_message(transforms: Sequence[TransformData]) -> bytes:
    """Serialize a tf2_msgs/TFMessage (a sequence of TransformStamped)."""
    w = _Writer()
    w.u32(len(transforms))
    for t in transforms:
        if len(t.translation) != 3 or len(t.rotation) != 4:
            raise ValueError("a transform has 3 translation and 4 rotation values, got "
                             f"{len(t.translation)} and {len(t.rotation)}")
        w.header(t.stamp_ns, t.frame_id)
        w.string(t.child_frame_id)
        w.doubles(t.translation)
        w.doubles(t.rotation)
    return w.bytes()


def decode_tf_message(data: bytes) -> list[TransformData]:
    """Decode a serialized tf2_msgs/TFMessage."""
    r = _Reader(data)
    result = []
    for _ in range(r.u32()):
        stamp, frame = r.header()
        child = r.string()
        result.append(TransformData(stamp, frame, child, r.doubles(3), r.doubles(4)))
    return result
