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


@dataclass(frozen=True)
class _Op:
    """One step of a compiled plan: a run of fixed-size fields, a string, or a sequence
    of primitives of one size, of strings or of messages."""

    kind: str  # "run", "string", "primitives", "strings" or "messages"
    advance: tuple[int, ...] = ()  # run: bytes advanced from a start position p, by p % 8
    size: int = 0  # primitives: element size in bytes
    plan: tuple[_Op, ...] = ()  # messages: the element's plan


def _align(pos: int, alignment: int) -> int:
    return (pos + alignment - 1) & -alignment


def _run_advance(items: Sequence[tuple[int, int]]) -> tuple[int, ...]:
    """The bytes that fixed fields (size, count) take from each start position modulo 8:
    alignment is at most 8, so the start's residue decides every padding."""
    advance = []
    for start in range(8):
        pos = start
        for size, count in items:
            if count:
                pos = _align(pos, size) + size * count
        advance.append(pos - start)
    return tuple(advance)


def _close_run(ops: list[_Op], run: list[tuple[int, int]]) -> None:
    """End the stretch of fixed-size fields collected so far as one run op (if any)."""
    if run:
        ops.append(_Op("run", _run_advance(run)))
        run.clear()


class _Compiler:
    """Flattens a type into ops: nested messages and fixed arrays are inlined, and each
    stretch of fixed-size fields between variable ones becomes one run."""

    def __init__(self, types: Mapping[str, Sequence[Field]]) -> None:
        self._types = types
        self._open: set[str] = set()

    def plan(self, type_name: str) -> tuple[_Op, ...]:
        ops: list[_Op] = []
        run: list[tuple[int, int]] = []
        self._emit(type_name, ops, run)
        _close_run(ops, run)
        return tuple(ops)

    def _emit(self, type_name: str, ops: list[_Op], run: list[tuple[int, int]]) -> None:
        if type_name not in self._types:
            raise MessageDefinitionError(f"definition of {type_name!r} is missing")
        if type_name in self._open:
            raise MessageDefinitionError(f"{type_name!r} contains itself")
        fields = self._types[type_name]
        if not fields:  # an empty struct is serialized as one uint8
            run.append((1, 1))
        self._open.add(type_name)
        for field in fields:
            if field.type == "wstring":
                raise MessageDefinitionError(
                    f"{type_name}.{field.name}: wstring fields are not supported"
                )
            if field.array is ArrayKind.SEQUENCE:
                _close_run(ops, run)
                if field.type in PRIMITIVE_SIZES:
                    ops.append(_Op("primitives", size=PRIMITIVE_SIZES[field.type]))
                elif field.type == "string":
                    ops.append(_Op("strings"))
                else:
                    ops.append(_Op("messages", plan=self.plan(field.type)))
                continue
            count = field.length if field.array is ArrayKind.FIXED else 1
            if field.type in PRIMITIVE_SIZES:
                run.append((PRIMITIVE_SIZES[field.type], count))
            elif field.type == "string":
                for _ in range(count):
                    _close_run(ops, run)
                    ops.append(_Op("string"))
            else:
                for _ in range(count):
                    self._emit(field.type, ops, run)
        self._open.discard(type_name)


class CdrMeasurer:
    """Measures CDR buffers of one message type.

    Args:
        type_name: the root type, ``pkg/msg/Type``.
        types: every type the root needs, as from
            :func:`omni_humanoid_tools.bag.message_definitions.parse_full_text`.

    Raises:
        MessageDefinitionError: a needed type is missing, contains itself, or uses
            ``wstring``.
    """

    def __init__(self, type_name: str, types: Mapping[str, Sequence[Field]]) -> None:
        self._root = normalize_type(type_name)
        # The recorder measures every message it writes (2000 a second in a run): one
        # flat plan instead of a walk of the nested definitions.
        self._plan = _Compiler(types).plan(self._root)

    def length(self, data: bytes | bytearray | memoryview) -> int:
        """The number of bytes the message occupies, header included (bytes).

        Raises:
            CdrError: unknown encapsulation, or ``data`` ends before the last field.
        """
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError(f"{self._root}: not a plain CDR buffer (header {bytes(data[:4])!r})")
        u32 = _U32_LE if data[1] == 1 else _U32_BE
        body = memoryview(data)[4:]
        end = self._skip(self._plan, body, 0, u32)
        if end > len(body):
            raise CdrError(f"{self._root}: buffer of {len(data)} bytes is truncated")
        return end + 4

    def _count(self, body: memoryview, pos: int, u32: struct.Struct) -> tuple[int, int]:
        pos = _align(pos, 4)
        if pos + 4 > len(body):
            raise CdrError(f"{self._root}: buffer is truncated")
        return u32.unpack_from(body, pos)[0], pos + 4

    def _skip(self, plan: tuple[_Op, ...], body: memoryview, pos: int,
              u32: struct.Struct) -> int:
        for op in plan:
            kind = op.kind
            if kind == "run":
                pos += op.advance[pos & 7]
                continue
            count, pos = self._count(body, pos, u32)
            if kind == "string":
                pos += count
            elif kind == "primitives":
                if count:
                    pos = _align(pos, op.size) + op.size * count
            elif kind == "strings":
                for _ in range(count):
                    length, pos = self._count(body, pos, u32)
                    pos += length
            else:
                for _ in range(count):
                    pos = self._skip(op.plan, body, pos, u32)
            if pos > len(body):
                raise CdrError(f"{self._root}: buffer is truncated")
        return pos
