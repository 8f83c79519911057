"""rosbag2 bag metadata (``metadata.yaml``, version 9) and QoS profile lists.

Both are emitted in the layout rosbag2 Jazzy's yaml-cpp writer produces, so a bag written
here and one written by ``ros2 bag record`` differ only in values. A topic's
``offered_qos_profiles`` is a YAML list of profiles (version 9: enums as names, durations as
``sec``/``nsec``); metadata.yaml holds it as a nested list, and the MCAP channel metadata (a
string map) holds the same list serialized as a YAML string, :func:`qos_profiles_yaml`.

Example:
    >>> print(qos_profiles_yaml([QosSpec(depth=10)]).splitlines()[:4])
    ['- history: keep_last', '  depth: 10', '  reliability: reliable', '  durability: volatile']
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from omni_humanoid_tools.errors import NotABagError

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"

#: rmw's RMW_DURATION_INFINITE, as the graph reports an unset deadline, lifespan or lease.
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807
INFINITE_NS = INFINITE_SEC * 1_000_000_000 + INFINITE_NSEC


@dataclass(frozen=True)
class QosSpec:
    """One offered QoS profile, with rmw's enum names and durations in ns.

    A duration of None ("use the default") is written as infinite, which is what rosbag2
    reads back from the graph for such publishers.
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int | None = None
    lifespan_ns: int | None = None
    liveliness: str = "automatic"
    liveliness_lease_ns: int | None = None
    avoid_ros_namespace_conventions: bool = False


def _duration_lines(name: str, ns: int | None, indent: str) -> list[str]:
    if ns is None or ns >= INFINITE_NS:
        sec, nsec = INFINITE_SEC, INFINITE_NSEC
    else:
        sec, nsec = divmod(ns, 1_000_000_000)
    return [f"{indent}{name}:", f"{indent}  sec: {sec}", f"{indent}  nsec: {nsec}"]


def _duration_ns(value: Any) -> int | None:
    if not isinstance(value, Mapping):
        return None
    ns = int(value.get("sec", 0)) * 1_000_000_000 + int(value.get("nsec", 0))
    return None if ns >= INFINITE_NS else ns


def qos_specs(profiles: Any) -> list[QosSpec]:
    """Profiles from a parsed v9 list, or from its YAML string (MCAP channel metadata).

    Raises:
        ValueError: not a list of profile mappings.
    """
    if isinstance(profiles, str):
        profiles = yaml.safe_load(profiles) if profiles.strip() else []
    if not isinstance(profiles, list) or not all(isinstance(p, Mapping) for p in profiles):
        raise ValueError(f"offered_qos_profiles is not a list of profiles: {profiles!r}")
    return [
        QosSpec(
            history=str(p.get("history", "unknown")),
            depth=int(p.get("depth", 0)),
            reliability=str(p.get("reliability", "unknown")),
            durability=str(p.get("durability", "unknown")),
            deadline_ns=_duration_ns(p.get("deadline")),
            lifespan_ns=_duration_ns(p.get("lifespan")),
            liveliness=str(p.get("liveliness", "unknown")),
            liveliness_lease_ns=_duration_ns(p.get("liveliness_lease_duration")),
            avoid_ros_namespace_conventions=bool(p.get("avoid_ros_namespace_conventions")),
        )
        for p in profiles
    ]


def qos_profiles_yaml(profiles: Sequence[QosSpec]) -> str:
    """The YAML list of a topic's offered profiles: the MCAP ``offered_qos_profiles`` string.

    Block style as yaml-cpp dumps it, no trailing newline; ``[]`` when empty.
    """
    if not profiles:
        return "[]"
    lines: list[str] = []
    for qos in profiles:
        avoid = "true" if qos.avoid_ros_namespace_conventions else "false"
        lines += [
            f"- history: {qos.history}",
            f"  depth: {qos.depth}",
            f"  reliability: {qos.reliability}",
            f"  durability: {qos.durability}",
            *_duration_lines("deadline", qos.deadline_ns, "  "),
            *_duration_lines("lifespan", qos.lifespan_ns, "  "),
            f"  liveliness: {qos.liveliness}",
            *_duration_lines("liveliness_lease_duration", qos.liveliness_lease_ns, "  "),
            f"  avoid_ros_namespace_conventions: {avoid}",
        ]
    return "\n".join(lines)


@dataclass
class TopicMetadata:
    """One entry of ``topics_with_message_count``.

    ``offered_qos_profiles`` is kept as the serialized YAML list (:func:`qos_profiles_yaml`);
    metadata.yaml shows it as a nested list.
    """

    name: str
    type: str  # pkg/msg/Type
    offered_qos_profiles: str
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0


@dataclass(frozen=True)
class FileMetadata:
    """One entry of ``files``: a storage file of the bag, times in ns."""

    path: str
    starting_time_ns: int
    duration_ns: int
    message_count: int


@dataclass
class BagMetadata:
    """The content of ``metadata.yaml``; times in ns (log time: the recorder's clock)."""

    topics: list[TopicMetadata]
    files: list[FileMetadata]
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    custom_data: dict[str, str] = field(default_factory=dict)
    compression_format: str = ""
    compression_mode: str = ""
    storage_identifier: str = "mcap"
    version: int = METADATA_VERSION
    ros_distro: str = ROS_DISTRO

    @property
    def relative_file_paths(self) -> list[str]:
        """The storage files, relative to the bag directory."""
        return [f.path for f in self.files]

    def topic(self, name: str) -> TopicMetadata | None:
        """The entry of topic ``name``, if recorded."""
        return next((t for t in self.topics if t.name == name), None)


def combine_files(
    parts: Sequence[BagMetadata], custom_data: Mapping[str, str] | None = None
) -> BagMetadata:
    """The metadata of a bag whose storage files, in order, are described by ``parts``.

    ``files`` lists every part's files; topics are merged by name (first seen first) with
    their counts added; the bag starts at its earliest file start and ends at its latest
    file end (files without messages are left out of both). ``custom_data`` defaults to the
    first part's that has any.

    Example:
        >>> a = BagMetadata([TopicMetadata("/a", "std_msgs/msg/String", "[]", message_count=2)],
        ...                 [FileMetadata("b_0.mcap", 10, 5, 2)])
        >>> b = BagMetadata([TopicMetadata("/a", "std_msgs/msg/String", "[]", message_count=1)],
        ...                 [FileMetadata("b_1.mcap", 20, 0, 1)])
        >>> bag = combine_files([a, b])
        >>> bag.relative_file_paths, bag.starting_time_ns, bag.duration_ns, bag.message_count
        (['b_0.mcap', 'b_1.mcap'], 10, 10, 3)
        >>> bag.topics[0].message_count
        3
    """
    topics: dict[str, TopicMetadata] = {}
    for part in parts:
        for topic in part.topics:
            known = topics.get(topic.name)
            if known is None:
                topics[topic.name] = replace(topic)
            else:
                known.message_count += topic.message_count
    files = [info for part in parts for info in part.files]
    with_messages = [f for f in files if f.message_count]
    start = min((f.starting_time_ns for f in with_messages), default=0)
    end = max((f.starting_time_ns + f.duration_ns for f in with_messages), default=0)
    if custom_data is None:
        custom_data = next((p.custom_data for p in parts if p.custom_data), {})
    return BagMetadata(
        topics=list(topics.values()),
        files=files,
        starting_time_ns=start,
        duration_ns=end - start,
        message_count=sum(f.message_count for f in files),
        custom_data=dict(custom_data),
    )


_PLAIN_RE = re.compile(r"^[A-Za-z_/][A-Za-z0-9_/.\-]*$")
_YAML_WORDS = {"true", "false", "yes", "no", "on", "off", "null", "y", "n"}


def _scalar(value: str) -> str:
    """A YAML scalar: plain when unambiguous, otherwise double quoted (as yaml-cpp does)."""
    if _PLAIN_RE.match(value) and value.lower() not in _YAML_WORDS:
        return value
    return json.dumps(value, ensure_ascii=False)


def _nested(key_line: str, block: str) -> list[str]:
    """``key:`` followed by a block-style YAML list indented under it (or ``key: []``)."""
    if block.strip() in ("", "[]"):
        return [f"{key_line}: []"]
    indent = " " * (len(key_line) - len(key_line.lstrip()) + 2)
    return [f"{key_line}:", *(indent + line for line in block.splitlines())]


def _body_lines(meta: BagMetadata) -> list[str]:
    lines = [
        f"version: {meta.version}",
        f"storage_identifier: {_scalar(meta.storage_identifier)}",
        "duration:",
        f"  nanoseconds: {meta.duration_ns}",
        "starting_time:",
        f"  nanoseconds_since_epoch: {meta.starting_time_ns}",
        f"message_count: {meta.message_count}",
    ]
    if meta.topics:
        lines.append("topics_with_message_count:")
        for topic in meta.topics:
            lines += [
                "  - topic_metadata:",
                f"      name: {_scalar(topic.name)}",
                f"      type: {_scalar(topic.type)}",
                f"      serialization_format: {_scalar(topic.serialization_format)}",
                *_nested("      offered_qos_profiles", topic.offered_qos_profiles),
                f"      type_description_hash: {_scalar(topic.type_description_hash)}",
                f"    message_count: {topic.message_count}",
            ]
    else:
        lines.append("topics_with_message_count: []")
    lines += [
        f"compression_format: {_scalar(meta.compression_format)}",
        f"compression_mode: {_scalar(meta.compression_mode)}",
    ]
    if meta.files:
        lines.append("relative_file_paths:")
        lines += [f"  - {_scalar(f.path)}" for f in meta.files]
        lines.append("files:")
        for info in meta.files:
            lines += [
                f"  - path: {_scalar(info.path)}",
                "    starting_time:",
                f"      nanoseconds_since_epoch: {info.starting_time_ns}",
                "    duration:",
                f"      nanoseconds: {info.duration_ns}",
                f"    message_count: {info.message_count}",
            ]
    else:
        lines += ["relative_file_paths: []", "files: []"]
    if meta.custom_data:
        lines.append("custom_data:")
        lines += [f"  {_scalar(k)}: {_scalar(v)}" for k, v in meta.custom_data.items()]
    else:
        lines.append("custom_data: ~")
    lines.append(f"ros_distro: {_scalar(meta.ros_distro)}")
    return lines


def serialized_metadata(meta: BagMetadata) -> str:
    """The bare BagMetadata YAML, as rosbag2 stores it in the MCAP ``rosbag2`` metadata record."""
    return "\n".join(_body_lines(meta))


def metadata_yaml(meta: BagMetadata) -> str:
    """The text of ``metadata.yaml`` (the metadata under ``rosbag2_bagfile_information``)."""
    body = "\n".join("  " + line for line in _body_lines(meta))
    return "rosbag2_bagfile_information:\n" + body + "\n"


def write_metadata(bag_dir: Path, meta: BagMetadata) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (a temporary file, then a rename)."""
    path = bag_dir / METADATA_FILE
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(metadata_yaml(meta), encoding="utf-8")
    os.replace(tmp, path)
    return path


def _get(dct: Mapping[str, Any], key: str, where: Path) -> Any:
    if key not in dct:
        raise NotABagError(f"{where}: metadata key {key!r} is missing")
    return dct[key]


def parse_metadata(dct: Mapping[str, Any], where: Path) -> BagMetadata:
    """A :class:`BagMetadata` from the parsed mapping under ``rosbag2_bagfile_information``.

    Raises:
        NotABagError: a required key is missing, a value has the wrong type, or the
            version is newer than 9.
    """
    try:
        return _parse_metadata(dct, where)
    except (TypeError, ValueError, AttributeError, KeyError, OverflowError) as exc:
        # A hand-edited or damaged file: a list where a mapping goes, text for a number.
        message = " ".join(str(exc).split())[:200]
        raise NotABagError(f"{where}: malformed metadata ({type(exc).__name__}: "
                           f"{message})") from None


def _parse_metadata(dct: Mapping[str, Any], where: Path) -> BagMetadata:
    if not isinstance(dct, Mapping):
        raise NotABagError(f"{where}: 'rosbag2_bagfile_information' is not a mapping")
    version = int(_get(dct, "version", where))
    if version > METADATA_VERSION:
        raise NotABagError(f"{where}: metadata version {version} is newer than {METADATA_VERSION}")
    topics = []
    for entry in _get(dct, "topics_with_message_count", where) or []:
        tm = _get(entry, "topic_metadata", where)
        qos = tm.get("offered_qos_profiles") or []
        if version >= METADATA_VERSION or not isinstance(qos, str):
            try:
                qos = qos_profiles_yaml(qos_specs(qos))
            except ValueError as exc:
                raise NotABagError(f"{where}: {exc}") from None
        topics.append(TopicMetadata(
            name=str(_get(tm, "name", where)),
            type=str(_get(tm, "type", where)),
            offered_qos_profiles=qos,
            type_description_hash=str(tm.get("type_description_hash", "") or ""),
            serialization_format=str(tm.get("serialization_format", "cdr")),
            message_count=int(entry.get("message_count", 0)),
        ))
    files = [
        FileMetadata(
            path=str(_get(f, "path", where)),
            starting_time_ns=int(f["starting_time"]["nanoseconds_since_epoch"]),
            duration_ns=int(f["duration"]["nanoseconds"]),
            message_count=int(f["message_count"]),
        )
        for f in dct.get("files") or []
    ]
    if not files:
        files = [FileMetadata(str(p), 0, 0, 0) for p in _get(dct, "relative_file_paths", where)]
    return BagMetadata(
        topics=topics,
        files=files,
        starting_time_ns=int(_get(dct, "starting_time", where)["nanoseconds_since_epoch"]),
        duration_ns=int(_get(dct, "duration", where)["nanoseconds"]),
        message_count=int(_get(dct, "message_count", where)),
        custom_data={str(k): str(v) for k, v in (dct.get("custom_data") or {}).items()},
        compression_format=str(dct.get("compression_format", "") or ""),
        compression_mode=str(dct.get("compression_mode", "") or ""),
        storage_identifier=str(_get(dct, "storage_identifier", where)),
        version=version,
        ros_distro=str(dct.get("ros_distro", "") or ""),
    )


def read_metadata(bag_dir: Path) -> BagMetadata:
    """Read ``bag_dir/metadata.yaml``.

    Raises:
        NotABagError: the file is missing, is not YAML, or lacks rosbag2 keys.
    """
    path = bag_dir / METADATA_FILE
    try:
        loaded = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise NotABagError(f"{bag_dir}: no {METADATA_FILE} (not a rosbag2 bag?)") from None
    except (OSError, yaml.YAMLError, ValueError) as exc:  # ValueError: not UTF-8
        raise NotABagError(f"{path}: cannot read: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise NotABagError(f"{path}: cannot read: nested too deeply") from None
    if not isinstance(loaded, dict) or "rosbag2_bagfile_information" not in loaded:
        raise NotABagError(f"{path}: no 'rosbag2_bagfile_information' mapping")
    return parse_metadata(loaded["rosbag2_bagfile_information"], path)
