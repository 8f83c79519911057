"""One MCAP storage file of a rosbag2 bag, written through the ``mcap`` library (no rclpy).

The file uses the ``ros2`` profile, one ``ros2msg`` schema per message type (the full
dependent text, as ``ros2 bag record`` writes it), ``cdr`` message encoding, and channel
metadata ``offered_qos_profiles`` (metadata.yaml's profile list as a YAML string) and
``topic_type_hash``. Like rosbag2, the file ends with a ``rosbag2`` metadata record holding
the serialized bag metadata; another one, written when the file is opened, carries
``custom_data`` for :mod:`omni_humanoid_tools.bag.recovery`. Each file is complete on its
own: its schemas, channels, summary and footer. A bag directory of one or more such files
is written by :class:`omni_humanoid_tools.bag.writer.BagWriter`.

Example:
    >>> import tempfile
    >>> from omni_humanoid_tools.bag.message_definitions import full_text, type_hash
    >>> from omni_humanoid_tools.bag.metadata import QosSpec, qos_profiles_yaml
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     storage = McapBagFile(Path(tmp) / "bag_0.mcap", custom_data={"run": "1"})
    ...     storage.add_topic("/chatter", "std_msgs/msg/String", qos_profiles_yaml([QosSpec()]),
    ...                       schema_text=full_text("std_msgs/msg/String"),
    ...                       type_description_hash=type_hash("std_msgs/msg/String"))
    ...     storage.write("/chatter", bytes.fromhex("000100000300000068690000"), 1_000)
    ...     meta = storage.close()
    >>> meta.files[0].path, meta.message_count, meta.custom_data
    ('bag_0.mcap', 1, {'run': '1'})
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from omni_humanoid_tools.bag.cdr_length import CdrMeasurer
from omni_humanoid_tools.bag.message_definitions import parse_full_text
from omni_humanoid_tools.bag.metadata import (
    BagMetadata,
    FileMetadata,
    TopicMetadata,
    serialized_metadata,
)
from omni_humanoid_tools.errors import (
    BagExistsError,
    BagInputError,
    CdrError,
    MessageDefinitionError,
)

_LOG = logging.getLogger(__name__)

#: rosbag2's MCAP chunk size (the C++ mcap library default), bytes.
DEFAULT_CHUNK_SIZE = 768 * 1024
COMPRESSIONS: dict[str, CompressionType] = {
    "none": CompressionType.NONE,
    "lz4": CompressionType.LZ4,
    "zstd": CompressionType.ZSTD,
}
#: Name of the MCAP metadata record rosbag2 uses for the serialized bag metadata.
ROSBAG2_METADATA_RECORD = "rosbag2"
LIBRARY = "omni_humanoid_tools.bag.writer"


def compression_type(name: str) -> CompressionType:
    """The MCAP chunk compression named ``none``, ``lz4`` or ``zstd``.

    Raises:
        BagInputError: another name.
    """
    try:
        return COMPRESSIONS[name]
    except KeyError:
        choices = ", ".join(COMPRESSIONS)
        raise BagInputError(f"unknown compression {name!r} (choose from {choices})") from None


@dataclass
class _Channel:
    id: int
    topic: TopicMetadata
    measurer: CdrMeasurer | None
    sequence: int = 0
    warned: bool = False


@dataclass
class _Stats:
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int = 0
    trimmed_bytes: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)


class McapBagFile:
    """One MCAP storage file of a bag.

    Not thread safe: call it from one thread (the recorder's writer thread).

    Args:
        path: the ``.mcap`` file to create (an existing file is refused).
        chunk_size: chunk size in bytes before a chunk is closed (bytes).
        compression: chunk compression, ``none`` (rosbag2's default), ``lz4`` or ``zstd``.
        custom_data: free key/value strings for the bag metadata (e.g. ``controller``).

    Raises:
        BagExistsError: ``path`` exists.
        BagInputError: unknown compression.
    """

    def __init__(
        self,
        path: Path,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "none",
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        compression_kind = compression_type(compression)
        self.path = path
        self.custom_data = dict(custom_data or {})
        try:
            self._stream: IO[bytes] = open(path, "xb")  # noqa: SIM115 (closed in close())
        except FileExistsError:
            raise BagExistsError(f"{path} already exists; refusing to overwrite it") from None
        self._writer = Writer(
            self._stream, chunk_size=chunk_size, compression=compression_kind
        )
        self._writer.start(profile=Profile.ROS2, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._stats = _Stats()
        self._closed = False
        self._writer.add_metadata(
            ROSBAG2_METADATA_RECORD, {"serialized_metadata": serialized_metadata(self.metadata())}
        )
        self._writer.flush()  # the magic, header and that record are on disk from the start

    @property
    def trimmed_bytes(self) -> int:
        """Bytes cut from buffers past their CDR end so far (bytes)."""
        return self._stats.trimmed_bytes

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._stats.message_count

    @property
    def start_ns(self) -> int | None:
        """The earliest log time written so far (ns); None before the first message."""
        return self._stats.start_ns

    @property
    def size_bytes(self) -> int:
        """Bytes handed to the file so far (bytes): closed chunks, not the open one.

        This is what rosbag2's MCAP storage reports as the file size when it decides to split.
        """
        return self._stream.tell()

    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: str,
        *,
        schema_text: str,
        type_description_hash: str,
    ) -> None:
        """Register a topic: its schema (once per type) and its channel.

        Args:
            name: topic name, e.g. ``/sim/ground_truth``.
            type_name: ``pkg/msg/Type``.
            offered_qos_profiles: the rosbag2 QoS YAML string
                (:func:`omni_humanoid_tools.bag.metadata.qos_profiles_yaml`).
            schema_text: the ``ros2msg`` full text
                (:func:`omni_humanoid_tools.bag.message_definitions.full_text`).
            type_description_hash: ``RIHS01_...``.

        Raises:
            BagInputError: the topic is already registered.
        """
        if name in self._channels:
            raise BagInputError(f"topic {name!r} is registered twice")
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=type_name, encoding=SchemaEncoding.ROS2, data=schema_text.encode("utf-8")
            )
            self._schemas[type_name] = schema_id
        try:
            measurer: CdrMeasurer | None = CdrMeasurer(
                type_name, parse_full_text(type_name, schema_text))
        except MessageDefinitionError as exc:
            _LOG.warning("%s: messages are stored untrimmed: %s", name, exc)
            measurer = None
        channel_id = self._writer.register_channel(
            topic=name,
            message_encoding=MessageEncoding.CDR,
            schema_id=schema_id,
            metadata={
                "offered_qos_profiles": offered_qos_profiles,
                "topic_type_hash": type_description_hash,
            },
        )
        topic = TopicMetadata(name, type_name, offered_qos_profiles, type_description_hash)
        self._channels[name] = _Channel(channel_id, topic, measurer)
        self._stats.per_topic[name] = 0

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
        sequence: int | None = None,
    ) -> None:
        """Append one serialized message, cut to its CDR length.

        Args:
            topic: a registered topic.
            data: the CDR bytes as received (trailing padding is removed).
            log_time_ns: receive time (ns, the recorder's clock).
            publish_time_ns: send time (ns); defaults to ``log_time_ns``.
            sequence: message counter; defaults to the count on this channel so far.

        Raises:
            BagInputError: the topic is not registered.
        """
        channel = self._channels.get(topic)
        if channel is None:
            raise BagInputError(f"topic {topic!r} is not registered")
        if channel.measurer is not None:
            try:
                length = channel.measurer.length(data)
            except CdrError as exc:
                if not channel.warned:
                    _LOG.warning("%s: storing a buffer as received: %s", topic, exc)
                    channel.warned = True
            else:
                self._stats.trimmed_bytes += len(data) - length
                data = data[:length]
        channel.sequence += 1
        self._writer.add_message(
            channel_id=channel.id,
            log_time=log_time_ns,
            data=data,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=(channel.sequence if sequence is None else sequence) & 0xFFFFFFFF,
        )
        stats = self._stats
        stats.message_count += 1
        stats.per_topic[topic] += 1
        if stats.start_ns is None or log_time_ns < stats.start_ns:
            stats.start_ns = log_time_ns
        stats.end_ns = max(stats.end_ns, log_time_ns)

    def flush(self) -> None:
        """Close the open chunk and push everything written so far to the OS.

        After a crash (SIGKILL) the file then holds every message written before this call.
        """
        self._writer.flush()

    def metadata(self) -> BagMetadata:
        """The metadata of this file alone, as written so far."""
        stats = self._stats
        start = stats.start_ns or 0
        duration = stats.end_ns - start if stats.message_count else 0
        topics = []
        for channel in self._channels.values():
            entry = channel.topic
            topics.append(TopicMetadata(
                entry.name, entry.type, entry.offered_qos_profiles, entry.type_description_hash,
                message_count=stats.per_topic[entry.name],
            ))
        return BagMetadata(
            topics=topics,
            files=[FileMetadata(self.path.name, start, duration, stats.message_count)],
            starting_time_ns=start,
            duration_ns=duration,
            message_count=stats.message_count,
            custom_data=dict(self.custom_data),
        )

    def close(self, bag_metadata: BagMetadata | None = None) -> BagMetadata:
        """Write the ``rosbag2`` metadata record, the summary and the footer; close the file.

        Args:
            bag_metadata: what the ``rosbag2`` record holds, as rosbag2 writes the whole bag's
                metadata so far into each file it closes; by default this file's metadata.

        Returns the metadata of this file alone. Calling it again returns the same metadata.
        """
        meta = self.metadata()
        if not self._closed:
            self._closed = True
            record = meta if bag_metadata is None else bag_metadata
            try:
                self._writer.add_metadata(
                    ROSBAG2_METADATA_RECORD, {"serialized_metadata": serialized_metadata(record)}
                )
                self._writer.finish()
                self._stream.flush()
                os.fsync(self._stream.fileno())
            finally:
                self._stream.close()
        return meta
