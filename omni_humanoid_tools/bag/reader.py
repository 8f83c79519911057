"""Reading rosbag2 MCAP bags without rclpy: locating, decoding, and scanning damaged files.

:class:`BagReader` reads a finished bag (a bag directory or a bare ``.mcap`` file) and decodes
messages with ``mcap_ros2``'s decoder from the schemas stored in the file, so it needs neither
ROS nor the installed message packages. :func:`scan_mcap` reads the complete records of an
MCAP file whose writer died (no summary, no footer, maybe a torn last record).

Example:
    >>> import tempfile
    >>> from omni_humanoid_tools.bag.metadata import QosSpec, qos_profiles_yaml
    >>> from omni_humanoid_tools.bag.writer import BagWriter
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     with BagWriter(Path(tmp) / "bag") as bag:
    ...         bag.add_topic("/chatter", "std_msgs/msg/String", qos_profiles_yaml([QosSpec()]))
    ...         bag.write("/chatter", bytes.fromhex("000100000300000068690000"), 1_000, 1_000)
    ...     with BagReader(Path(tmp) / "bag") as bag:
    ...         [(m.topic, m.log_time_ns, m.message.data) for m in bag.messages()]
    [('/chatter', 1000, 'hi')]
"""

from __future__ import annotations

import io
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader, make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from omni_humanoid_tools.bag.metadata import (
    METADATA_FILE,
    BagMetadata,
    FileMetadata,
    TopicMetadata,
    read_metadata,
)
from omni_humanoid_tools.errors import NotABagError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")


@dataclass(frozen=True)
class BagLocation:
    """Where a bag's pieces are: its directory (None for a bare file) and MCAP file."""

    bag_dir: Path | None
    mcap_path: Path
    metadata: BagMetadata | None


def locate_bag(path: str | Path) -> BagLocation:
    """Find the MCAP file of a bag directory (with or without metadata.yaml) or a bare file.

    Raises:
        NotABagError: the path does not exist, or holds no single ``.mcap`` file.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise NotABagError(f"{path} is not an .mcap file")
        return BagLocation(None, path, None)
    if not path.is_dir():
        raise NotABagError(f"{path} does not exist")
    if (path / METADATA_FILE).is_file():
        meta = read_metadata(path)
        if meta.storage_identifier != "mcap":
            raise NotABagError(f"{path}: storage {meta.storage_identifier!r} is not mcap")
        files = meta.relative_file_paths
        if len(files) != 1:
            raise NotABagError(f"{path}: expected one storage file, metadata lists {len(files)}")
        mcap_path = path / Path(files[0]).name
        if not mcap_path.is_file():
            raise NotABagError(f"{path}: storage file {mcap_path.name} is missing")
        return BagLocation(path, mcap_path, meta)
    candidates = sorted(path.glob("*.mcap"))
    if len(candidates) != 1:
        raise NotABagError(
            f"{path} is not a bag: no {METADATA_FILE} and {len(candidates)} .mcap files"
        )
    return BagLocation(path, candidates[0], None)


@dataclass(frozen=True)
class BagMessage:
    """One decoded message: topic, log and publish times (ns), and the decoded object."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


def _complete_length(stream: IO[bytes], size: int) -> tuple[int, bool]:
    """Bytes of ``stream`` made of whole records, and whether a footer (file end) was found."""
    stream.seek(0)
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise NotABagError("not an MCAP file (bad magic)")
    pos = len(MCAP_MAGIC)
    while True:
        head = stream.read(_RECORD_HEADER.size)
        if len(head) < _RECORD_HEADER.size:
            return pos, False
        opcode, length = _RECORD_HEADER.unpack(head)
        end = pos + _RECORD_HEADER.size + length
        if end > size:
            return pos, False
        if opcode == Opcode.FOOTER:
            stream.seek(end)
            complete = stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
            return (end + len(MCAP_MAGIC), True) if complete else (pos, False)
        pos = end
        stream.seek(pos)


class _Prefix(io.RawIOBase):
    """The first ``limit`` bytes of a binary file, as a readable stream."""

    def __init__(self, stream: IO[bytes], limit: int) -> None:
        super().__init__()
        self._stream = stream
        self._left = limit
        stream.seek(0)

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        view = memoryview(buffer).cast("B")
        wanted = min(len(view), self._left)
        if wanted <= 0:
            return 0
        data = self._stream.read(wanted)
        view[: len(data)] = data
        self._left -= len(data)
        return len(data)


@dataclass
class McapScan:
    """What :func:`scan_mcap` could read from an MCAP file, in file order."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    complete: bool = False  # the file has its footer
    readable_bytes: int = 0  # leading bytes holding whole, valid records
    file_bytes: int = 0
    problem: str = ""  # why reading stopped early, if it did


def scan_mcap(path: Path) -> McapScan:
    """Read every whole record of ``path``, even if the file lacks its summary and footer.

    A torn last record (the writer was killed mid-write) is skipped; a chunk that fails its
    CRC ends the scan there.

    Raises:
        NotABagError: the file is missing or not MCAP.
    """
    scan = McapScan()
    try:
        stream = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise NotABagError(f"cannot open {path}: {exc}") from None
    with stream:
        scan.file_bytes = path.stat().st_size
        try:
            length, scan.complete = _complete_length(stream, scan.file_bytes)
        except NotABagError:
            raise NotABagError(f"{path} is not an MCAP file (bad magic)") from None
        reader = StreamReader(io.BufferedReader(_Prefix(stream, length)), validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Message):
                    scan.messages.append(record)
                elif isinstance(record, Channel):
                    scan.channels[record.id] = record
                elif isinstance(record, Schema):
                    scan.schemas[record.id] = record
                elif isinstance(record, Metadata):
                    scan.metadata.append(record)
        except EndOfFile:
            pass
        except (McapError, ValueError, struct.error) as exc:
            scan.problem = f"stopped at a damaged record: {exc}"
            scan.complete = False
        scan.readable_bytes = length
    return scan


class BagReader:
    """A finished bag opened for reading; a context manager.

    Args:
        path: a bag directory (metadata.yaml and one ``.mcap``) or a bare ``.mcap`` file.

    Raises:
        NotABagError: not a bag, or the MCAP file lacks its summary (run ``recover``).
    """

    def __init__(self, path: str | Path) -> None:
        self.location = locate_bag(path)
        self._stream: IO[bytes] | None = None
        self._reader: SeekingReader | None = None

    def open(self) -> BagReader:
        """Open the MCAP file and read its summary."""
        path = self.location.mcap_path
        stream = open(path, "rb")  # noqa: SIM115 (closed in close())
        try:
            _, complete = _complete_length(stream, path.stat().st_size)
        except NotABagError:
            stream.close()
            raise NotABagError(f"{path} is not an MCAP file (bad magic)") from None
        if not complete:
            stream.close()
            where = self.location.bag_dir or path
            raise NotABagError(
                f"{path} has no MCAP summary/footer (recorder killed?); "
                f"run 'omni-humanoid recover {where}' first"
            )
        stream.seek(0)
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert isinstance(reader, SeekingReader)
        self._stream, self._reader = stream, reader
        return self

    def __enter__(self) -> BagReader:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        if self._stream is not None:
            self._stream.close()
        self._stream, self._reader = None, None

    @property
    def reader(self) -> SeekingReader:
        """The underlying ``mcap`` reader.

        Raises:
            NotABagError: the bag is not open.
        """
        if self._reader is None:
            raise NotABagError(f"{self.location.mcap_path} is not open")
        return self._reader

    @property
    def name(self) -> str:
        """The bag's name: its directory name, or the file stem of a bare file."""
        if self.location.bag_dir is not None:
            return self.location.bag_dir.name
        return self.location.mcap_path.stem

    def topics(self) -> dict[str, str]:
        """Topic name to ``pkg/msg/Type`` of every channel."""
        summary = self.reader.get_summary()
        assert summary is not None
        return {
            ch.topic: summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else ""
            for ch in summary.channels.values()
        }

    def message_counts(self) -> dict[str, int]:
        """Topic name to number of messages, from the summary statistics."""
        summary = self.reader.get_summary()
        assert summary is not None
        counts = {ch.topic: 0 for ch in summary.channels.values()}
        if summary.statistics is not None:
            for channel_id, count in summary.statistics.channel_message_counts.items():
                counts[summary.channels[channel_id].topic] += count
        return counts

    def metadata(self) -> BagMetadata:
        """metadata.yaml if present, otherwise the same fields rebuilt from the MCAP summary."""
        if self.location.metadata is not None:
            return self.location.metadata
        summary = self.reader.get_summary()
        assert summary is not None
        counts = self.message_counts()
        topics = [
            TopicMetadata(
                ch.topic,
                summary.schemas[ch.schema_id].name,
                ch.metadata.get("offered_qos_profiles", ""),
                ch.metadata.get("topic_type_hash", ""),
                serialization_format=ch.message_encoding,
                message_count=counts[ch.topic],
            )
            for ch in summary.channels.values()
        ]
        stats = summary.statistics
        start = stats.message_start_time if stats else 0
        duration = (stats.message_end_time - start) if stats else 0
        total = stats.message_count if stats else 0
        return BagMetadata(
            topics=topics,
            files=[FileMetadata(self.location.mcap_path.name, start, duration, total)],
            starting_time_ns=start,
            duration_ns=duration,
            message_count=total,
        )

    def raw_messages(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log time ns, CDR bytes) of ``topics`` (all if None) in log-time order."""
        wanted = None if topics is None else list(topics)
        for _schema, channel, message in self.reader.iter_messages(
            topics=wanted, log_time_order=True
        ):
            yield channel.topic, message.log_time, message.data

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Decoded messages of ``topics`` (all if None) in log-time order."""
        wanted = None if topics is None else list(topics)
        for _schema, channel, message, decoded in self.reader.iter_decoded_messages(
            topics=wanted, log_time_order=True
        ):
            yield BagMessage(channel.topic, message.log_time, message.publish_time, decoded)
