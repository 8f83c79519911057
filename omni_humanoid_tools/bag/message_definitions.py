"""ROS 2 ``.msg`` definitions: locating them, the ``ros2msg`` full text, type hashes, parsing.

The full text matches what ``ros2 bag record`` (rosbag2's ``LocalMessageDefinitionSource``)
stores as an MCAP schema: the root ``.msg`` file verbatim (comments included), then, for every
dependency found depth-first in sorted order, a newline, a line of 80 ``=``, a line
``MSG: <type as written in the field>`` and that dependency's file verbatim.

Example:
    >>> text = full_text("geometry_msgs/msg/PointStamped")
    >>> [line for line in text.splitlines() if line.startswith("MSG: ")]
    ['MSG: geometry_msgs/Point', 'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
"""

from __future__ import annotations

import json
import os
import re
import sys
from dataclasses import dataclass
from enum import Enum
from functools import cache
from pathlib import Path

from omni_humanoid_tools.errors import MessageDefinitionError

DELIMITER = "=" * 80 + "\n"

#: Types that are not messages (rosbag2's list; ``wstring`` is deliberately absent there).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8",
    "int16", "uint16", "int32", "uint32", "int64", "uint64", "string",
})

#: Field types at line starts, as rosbag2 finds dependencies in a ``.msg`` text.
_DEPENDENCY_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_RE = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")
_FIELD_RE = re.compile(
    r"^(?P<base>[a-zA-Z][a-zA-Z0-9_/]*)(?:<=(?P<strbound>\d+))?"
    r"(?P<array>\[(?P<bounded><=)?(?P<size>\d*)\])?\s+(?P<rest>.*)$"
)
_CONSTANT_RE = re.compile(rf"^{_NAME}\s*=")


def split_type(type_name: str) -> tuple[str, str, str]:
    """Split ``pkg/Type`` or ``pkg/msg/Type`` into ``(pkg, "msg", Type)``.

    Raises:
        MessageDefinitionError: the name has neither form.
    """
    match = _TYPE_RE.match(type_name)
    if match is None:
        raise MessageDefinitionError(f"not a ROS message type name: {type_name!r}")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` as ``pkg/msg/Type``."""
    package, namespace, name = split_type(type_name)
    return f"{package}/{namespace}/{name}"


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(prefix) / "share" for prefix in prefixes]


def find_interface_file(type_name: str, extension: str = ".msg") -> Path:
    """The installed ``share/<pkg>/msg/<Type><extension>`` file of ``type_name``.

    Searches every ``AMENT_PREFIX_PATH`` entry, then the running Python's prefix (the venv).

    Raises:
        MessageDefinitionError: no such file is installed.
    """
    package, namespace, name = split_type(type_name)
    candidates = [share / package / namespace / f"{name}{extension}" for share in _share_dirs()]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    searched = ", ".join(str(c) for c in candidates)
    raise MessageDefinitionError(f"no {extension} file for {type_name!r} (searched {searched})")


#: ``.msg`` texts written here for types whose package the pip-only install lacks,
#: verbatim from their ROS 2 Jazzy package (an installed file takes precedence).
BUNDLED_DEFINITIONS: dict[str, str] = {
    # tf2_msgs/msg/TFMessage.msg (ros2/geometry2, jazzy)
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
}


@cache
def _msg_text(type_name: str) -> str:
    try:
        return find_interface_file(type_name).read_text(encoding="utf-8")
    except MessageDefinitionError:
        bundled = BUNDLED_DEFINITIONS.get(normalize_type(type_name))
        if bundled is None:
            raise
        return bundled


def _dependencies(text: str, package: str) -> list[str]:
    deps: set[str] = set()
    for match in _DEPENDENCY_RE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


@cache
def full_text(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (``pkg/msg/Type``), as rosbag2 writes.

    Raises:
        MessageDefinitionError: a ``.msg`` file of the type or a dependency is missing.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(f"definition of {type_name!r} nests too deeply")
        text = _msg_text(name)
        result = text
        for dep in _dependencies(text, split_type(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(type_name, 50)


@cache
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type hash from the installed ``.json`` type description, or ``""``."""
    try:
        path = find_interface_file(type_name, ".json")
    except MessageDefinitionError:
        return ""
    wanted = normalize_type(type_name)
    for entry in json.loads(path.read_text(encoding="utf-8")).get("type_hashes", []):
        if entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


class ArrayKind(Enum):
    """How many values a field holds."""

    SCALAR = "scalar"
    FIXED = "fixed"        # T[N]: exactly N values, no length prefix
    SEQUENCE = "sequence"  # T[] or T[<=N]: a uint32 length, then the values


@dataclass(frozen=True)
class Field:
    """One field of a message: ``type`` is a primitive name or a ``pkg/msg/Type``."""

    name: str
    type: str
    array: ArrayKind = ArrayKind.SCALAR
    length: int = 0  # N of a fixed array

    @property
    def is_primitive(self) -> bool:
        """Whether ``type`` is a primitive (``string`` included)."""
        return self.type in PRIMITIVE_TYPES or self.type == "wstring"


def parse_msg(text: str, package: str) -> list[Field]:
    """The fields of one ``.msg`` text, skipping comments and constants.

    A type without a package (``Pose``) belongs to ``package``.

    Example:
        >>> [(f.name, f.type, f.array.value, f.length)
        ...  for f in parse_msg("float64[3] v  # m/s\\nPose[] p\\nint8 A=1", "geometry_msgs")]
        [('v', 'float64', 'fixed', 3), ('p', 'geometry_msgs/msg/Pose', 'sequence', 0)]

    Raises:
        MessageDefinitionError: a line is not a field, a constant or a comment.
    """
    fields: list[Field] = []
    for raw_line in text.splitlines():
        line = raw_line.split("#", 1)[0].strip()
        if not line:
            continue
        match = _FIELD_RE.match(line)
        if match is None:
            raise MessageDefinitionError(f"cannot parse .msg line {raw_line!r}")
        rest = match.group("rest").strip()
        if _CONSTANT_RE.match(rest):
            continue
        base = match.group("base")
        if base not in PRIMITIVE_TYPES and base != "wstring":
            base = normalize_type(base if "/" in base else f"{package}/{base}")
        size = match.group("size")
        if match.group("array") is None:
            array, length = ArrayKind.SCALAR, 0
        elif match.group("bounded") or not size:
            array, length = ArrayKind.SEQUENCE, 0
        else:
            array, length = ArrayKind.FIXED, int(size)
        fields.append(Field(rest.split()[0], base, array, length))
    return fields


def parse_full_text(type_name: str, text: str) -> dict[str, list[Field]]:
    """Every type in a ``ros2msg`` full text, keyed by ``pkg/msg/Type``, the root included.

    Raises:
        MessageDefinitionError: a section header or a field cannot be parsed.
    """
    sections: list[tuple[str, str]] = []
    parts = text.split(DELIMITER)
    sections.append((type_name, parts[0]))
    for part in parts[1:]:
        header, _, body = part.partition("\n")
        if not header.startswith("MSG: "):
            raise MessageDefinitionError(f"bad section header {header!r} in {type_name!r}")
        sections.append((header[len("MSG: "):].strip(), body))
    types: dict[str, list[Field]] = {}
    for name, body in sections:
        full = normalize_type(name)
        types[full] = parse_msg(body, split_type(full)[0])
    return types
