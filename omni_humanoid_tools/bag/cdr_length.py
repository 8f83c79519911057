"""The exact length of a CDR-encoded ROS 2 message, found by walking its definition.

rclpy's serialized buffers (``raw=True`` subscriptions, ``serialize_message``) can carry
alignment padding or stale bytes past the last field. Some readers reject those (rosbags
accepts at most 3 extra bytes), so the bag writer stores each message cut to
:meth:`CdrMeasurer.length`.

Layout (XCDR1, as ROS 2 Jazzy's rmw implementations use): a 4-byte encapsulation header
(``00 01`` little endian, ``00 00`` big endian, two option bytes), then the fields in order,
each primitive aligned to its own size (at most 8) relative to the byte after the header;
strings and sequences are a ``uint32`` count followed by the bytes/elements.

Example:
    >>> from omni_humanoid_tools.bag.message_definitions import full_text, parse_full_text
    >>> types = parse_full_text("std_msgs/msg/String", "string data\\n")
    >>> measurer = CdrMeasurer("std_msgs/msg/String", types)
    >>> measurer.length(bytes.fromhex("00010000 03000000 686900 00 deadbeef"))
    11
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

from omni_humanoid_tools.bag.message_definitions import ArrayKind, Field, normalize_type
from omni_humanoid_tools.errors import CdrError, MessageDefinitionError

#: Size in bytes (and alignment) of each fixed-size primitive.
PRIMITIVE_SIZES: dict[str, int] = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1,
    "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float32": 4,
    "int64": 8, "uint64": 8, "float64": 8,
}

_U32_LE = struct.Struct("<I")
_U32_BE = struct.Struct(">I")


class _Kind(Enum):
    PRIMITIVE = 1
    STRING = 2
    MESSAGE = 3


@dataclass(frozen=True)
class _Step:
    kind: _Kind
    array: ArrayKind
    count: int  # elements of a fixed array, 1 for a scalar
    size: int = 0  # primitive size in bytes
    type: str = ""  # nested message type


def _align(pos: int, alignment: int) -> int:
    return (pos + alignment - 1) & -alignment


class CdrMeasurer:
    """Measures CDR buffers of one message type.

    Args:
        type_name: the root type, ``pkg/msg/Type``.
        types: every type the root needs, as from
            :func:`omni_humanoid_tools.bag.message_definitions.parse_full_text`.

    Raises:
        MessageDefinitionError: a needed type is missing, or uses ``wstring``.
    """

    def __init__(self, type_name: str, types: Mapping[str, Sequence[Field]]) -> None:
        self._root = normalize_type(type_name)
        self._plans: dict[str, tuple[_Step, ...]] = {}
        self._compile(self._root, types)

    def _compile(self, type_name: str, types: Mapping[str, Sequence[Field]]) -> None:
        if type_name in self._plans:
            return
        if type_name not in types:
            raise MessageDefinitionError(f"definition of {type_name!r} is missing")
        fields = types[type_name]
        steps: list[_Step] = []
        if not fields:  # an empty struct is serialized as one uint8
            steps.append(_Step(_Kind.PRIMITIVE, ArrayKind.SCALAR, 1, 1))
        self._plans[type_name] = ()  # guards against recursion while compiling
        for field in fields:
            count = field.length if field.array is ArrayKind.FIXED else 1
            if field.type in PRIMITIVE_SIZES:
                size = PRIMITIVE_SIZES[field.type]
                steps.append(_Step(_Kind.PRIMITIVE, field.array, count, size))
            elif field.type == "string":
                steps.append(_Step(_Kind.STRING, field.array, count))
            elif field.type == "wstring":
                raise MessageDefinitionError(
                    f"{type_name}.{field.name}: wstring fields are not supported"
                )
            else:
                self._compile(field.type, types)
                steps.append(_Step(_Kind.MESSAGE, field.array, count, type=field.type))
        self._plans[type_name] = tuple(steps)

    def length(self, data: bytes | bytearray | memoryview) -> int:
        """The number of bytes the message occupies, header included (bytes).

        Raises:
            CdrError: unknown encapsulation, or ``data`` ends before the last field.
        """
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError(f"{self._root}: not a plain CDR buffer (header {bytes(data[:4])!r})")
        u32 = _U32_LE if data[1] == 1 else _U32_BE
        body = memoryview(data)[4:]
        end = self._skip(self._root, body, 0, u32)
        if end > len(body):
            raise CdrError(f"{self._root}: buffer of {len(data)} bytes is truncated")
        return end + 4

    def _count(self, body: memoryview, pos: int, u32: struct.Struct) -> tuple[int, int]:
        pos = _align(pos, 4)
        if pos + 4 > len(body):
            raise CdrError(f"{self._root}: buffer is truncated")
        return u32.unpack_from(body, pos)[0], pos + 4

    def _skip(self, type_name: str, body: memoryview, pos: int, u32: struct.Struct) -> int:
        for step in self._plans[type_name]:
            count = step.count
            if step.array is ArrayKind.SEQUENCE:
                count, pos = self._count(body, pos, u32)
            if count == 0:
                continue
            if step.kind is _Kind.PRIMITIVE:
                pos = _align(pos, step.size) + step.size * count
            elif step.kind is _Kind.STRING:
                for _ in range(count):
                    length, pos = self._count(body, pos, u32)
                    pos += length
            else:
                for _ in range(count):
                    pos = self._skip(step.type, body, pos, u32)
            if pos > len(body):
                raise CdrError(f"{self._root}: buffer is truncated")
        return pos
