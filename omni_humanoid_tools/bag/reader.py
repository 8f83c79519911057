"""Reading rosbag2 MCAP bags without rclpy: locating their storage files, decoding messages.

:class:`BagReader` reads a finished bag (a bag directory or a bare ``.mcap`` file) and decodes
messages with ``mcap_ros2``'s decoder from the schemas stored in the files, so it needs neither
ROS nor the installed message packages. A bag split into several storage files
(``<name>_0.mcap``, ``<name>_1.mcap``, ...) reads as one: its messages come from every file,
in log-time order across files. Files whose writer died are read by
:func:`omni_humanoid_tools.bag.scan.scan_mcap`.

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

import heapq
import io
import re
from collections.abc import Iterable, Iterator
from contextlib import contextmanager, redirect_stderr
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import yaml
from mcap.reader import SeekingReader, make_reader
from mcap.records import Metadata
from mcap.summary import Summary
from mcap_ros2.decoder import DecoderFactory

from omni_humanoid_tools.bag.mcap_file import ROSBAG2_METADATA_RECORD
from omni_humanoid_tools.bag.metadata import (
    METADATA_FILE,
    BagMetadata,
    FileMetadata,
    TopicMetadata,
    combine_files,
    read_metadata,
)
from omni_humanoid_tools.bag.scan import complete_length
from omni_humanoid_tools.errors import NotABagError

_INDEX_RE = re.compile(r"_(\d+)\.mcap$")


def storage_order(name: str) -> tuple[int, str]:
    """Sort key of storage file names: rosbag2's ``<bag>_<index>.mcap`` by index.

    Example:
        >>> sorted(["run_10.mcap", "run_2.mcap", "run_0.mcap"], key=storage_order)
        ['run_0.mcap', 'run_2.mcap', 'run_10.mcap']
    """
    match = _INDEX_RE.search(name)
    return (int(match[1]) if match else -1, name)


@dataclass(frozen=True)
class BagLocation:
    """Where a bag's pieces are: its directory (None for a bare file) and MCAP files."""

    bag_dir: Path | None
    mcap_paths: tuple[Path, ...]  # in storage order
    metadata: BagMetadata | None


def locate_bag(path: str | Path) -> BagLocation:
    """Find the MCAP files of a bag directory (with or without metadata.yaml) or a bare file.

    With metadata.yaml, the files it lists; without, every ``.mcap`` file of the directory in
    rosbag2's order (as ``ros2 bag reindex`` finds them).

    Raises:
        NotABagError: the path does not exist, holds no ``.mcap`` file, or lacks a file its
            metadata.yaml lists.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise NotABagError(f"{path} is not an .mcap file")
        return BagLocation(None, (path,), None)
    if not path.is_dir():
        raise NotABagError(f"{path} does not exist")
    if (path / METADATA_FILE).is_file():
        meta = read_metadata(path)
        if meta.storage_identifier != "mcap":
            raise NotABagError(f"{path}: storage {meta.storage_identifier!r} is not mcap")
        if not meta.relative_file_paths:
            raise NotABagError(f"{path}: {METADATA_FILE} lists no storage file")
        paths = tuple(path / Path(name).name for name in meta.relative_file_paths)
        missing = [p.name for p in paths if not p.is_file()]
        if missing:
            raise NotABagError(f"{path}: storage file {', '.join(missing)} is missing")
        return BagLocation(path, paths, meta)
    candidates = sorted(path.glob("*.mcap"), key=lambda p: storage_order(p.name))
    if not candidates:
        raise NotABagError(f"{path} is not a bag: no {METADATA_FILE} and no .mcap file")
    return BagLocation(path, tuple(candidates), None)


def rosbag2_custom_data(records: Iterable[Metadata]) -> dict[str, str]:
    """``custom_data`` of the last readable ``rosbag2`` metadata record of a file."""
    for record in reversed(list(records)):
        if record.name != ROSBAG2_METADATA_RECORD:
            continue
        try:
            loaded = yaml.safe_load(record.metadata.get("serialized_metadata", ""))
        except yaml.YAMLError:
            continue
        if isinstance(loaded, dict):
            return {str(k): str(v) for k, v in (loaded.get("custom_data") or {}).items()}
    return {}


@contextmanager
def damaged_data(where: Path) -> Iterator[None]:
    """Turn what the mcap library or a message decoder raises on damaged bytes into a
    one-line :class:`NotABagError` naming ``where``.

    A file that has its footer is read through the ``mcap`` and ``mcap_ros2`` libraries,
    which raise many types on bad bytes (McapError, struct.error, UnicodeDecodeError,
    OverflowError, OSError from a seek, zstandard's and lz4's errors, the ``.msg``
    parser's); each means the same here: the file is damaged.
    """
    try:
        yield
    except NotABagError:
        raise
    except Exception as exc:  # any of the libraries' errors (see above)
        message = " ".join(str(exc).split())[:200]
        raise NotABagError(f"{where}: damaged MCAP data ({type(exc).__name__}: {message})"
                           ) from None


class _QuietDecoderFactory(DecoderFactory):
    """mcap_ros2's decoder factory without the ``.msg`` parser's own lines on stderr: a
    damaged schema is one error (:func:`damaged_data`), as every other bad input."""

    def decoder_for(self, message_encoding: str, schema: Any) -> Any:
        with redirect_stderr(io.StringIO()):  # no yield inside: only this call is quiet
            return super().decoder_for(message_encoding, schema)


def _summary(reader: SeekingReader) -> Summary:
    summary = reader.get_summary()
    if summary is None:
        raise NotABagError("the MCAP footer points to no summary")
    return summary


@dataclass(frozen=True)
class BagMessage:
    """One decoded message: topic, log and publish times (ns), and the decoded object."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


class BagReader:
    """A finished bag opened for reading; a context manager.

    Args:
        path: a bag directory (metadata.yaml and its ``.mcap`` files) or a bare ``.mcap``
            file.

    Raises:
        NotABagError: not a bag, or an MCAP file lacks its summary (run ``recover``).
    """

    def __init__(self, path: str | Path) -> None:
        self.location = locate_bag(path)
        self._files: list[tuple[IO[bytes], SeekingReader]] = []

    def open(self) -> BagReader:
        """Open every MCAP file of the bag and read their summaries."""
        try:
            for path in self.location.mcap_paths:
                self._files.append(self._open_file(path))
        except BaseException:
            self.close()
            raise
        return self

    def _open_file(self, path: Path) -> tuple[IO[bytes], SeekingReader]:
        stream = open(path, "rb")  # noqa: SIM115 (closed in close())
        try:
            _, complete = complete_length(stream, path.stat().st_size)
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
        try:
            with damaged_data(path):
                reader = make_reader(stream, decoder_factories=[_QuietDecoderFactory()])
        except NotABagError:
            stream.close()
            raise
        assert isinstance(reader, SeekingReader)
        return stream, reader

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
        """Close the files."""
        for stream, _reader in self._files:
            stream.close()
        self._files = []

    @property
    def readers(self) -> list[SeekingReader]:
        """The underlying ``mcap`` reader of each file, in storage order.

        Raises:
            NotABagError: the bag is not open.
        """
        if not self._files:
            raise NotABagError(f"{self.location.mcap_paths[0]} is not open")
        return [reader for _stream, reader in self._files]

    @property
    def where(self) -> Path:
        """The bag's directory, or its bare file: what its errors name."""
        return self.location.bag_dir or self.location.mcap_paths[0]

    @property
    def name(self) -> str:
        """The bag's name: its directory name, or the file stem of a bare file."""
        if self.location.bag_dir is not None:
            return self.location.bag_dir.name
        return self.location.mcap_paths[0].stem

    def topics(self) -> dict[str, str]:
        """Topic name to ``pkg/msg/Type`` of every channel of every file."""
        topics: dict[str, str] = {}
        with damaged_data(self.where):
            for reader in self.readers:
                summary = _summary(reader)
                for ch in summary.channels.values():
                    schema = summary.schemas.get(ch.schema_id)
                    topics.setdefault(ch.topic, schema.name if schema is not None else "")
        return topics

    def message_counts(self) -> dict[str, int]:
        """Topic name to number of messages in all files, from the summary statistics."""
        counts: dict[str, int] = {}
        with damaged_data(self.where):
            for reader in self.readers:
                for topic, count in _file_counts(reader).items():
                    counts[topic] = counts.get(topic, 0) + count
        return counts

    def metadata(self) -> BagMetadata:
        """metadata.yaml if present, otherwise the same fields rebuilt from the MCAP files:
        their summaries, and ``custom_data`` from their ``rosbag2`` records."""
        if self.location.metadata is not None:
            return self.location.metadata
        with damaged_data(self.where):
            return combine_files([
                _file_metadata(path, reader)
                for path, reader in zip(self.location.mcap_paths, self.readers, strict=True)
            ])

    def raw_messages(
        self, topics: Iterable[str] | None = None
    ) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log time ns, CDR bytes) of ``topics`` (all if None) in log-time order.

        Raises:
            NotABagError: damaged data (:func:`damaged_data`).
        """
        wanted = None if topics is None else list(topics)
        with damaged_data(self.where):
            per_file = [
                ((channel.topic, message.log_time, message.data)
                 for _schema, channel, message in reader.iter_messages(
                     topics=wanted, log_time_order=True))
                for reader in self.readers
            ]
            yield from heapq.merge(*per_file, key=lambda item: item[1])

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Decoded messages of ``topics`` (all if None) in log-time order.

        Raises:
            NotABagError: damaged data (:func:`damaged_data`).
        """
        wanted = None if topics is None else list(topics)
        with damaged_data(self.where):
            per_file = [
                (BagMessage(channel.topic, message.log_time, message.publish_time, decoded)
                 for _schema, channel, message, decoded in reader.iter_decoded_messages(
                     topics=wanted, log_time_order=True))
                for reader in self.readers
            ]
            yield from heapq.merge(*per_file, key=lambda item: item.log_time_ns)


def _file_counts(reader: SeekingReader) -> dict[str, int]:
    """Topic name to number of messages of one file, from its summary statistics."""
    summary = _summary(reader)
    counts = {ch.topic: 0 for ch in summary.channels.values()}
    if summary.statistics is not None:
        for channel_id, count in summary.statistics.channel_message_counts.items():
            counts[summary.channels[channel_id].topic] += count
    return counts


def _file_metadata(path: Path, reader: SeekingReader) -> BagMetadata:
    """The metadata of one complete MCAP file, from its summary and ``rosbag2`` records."""
    summary = _summary(reader)
    counts = _file_counts(reader)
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
    total = stats.message_count if stats else 0
    start = stats.message_start_time if stats and total else 0
    duration = (stats.message_end_time - start) if stats and total else 0
    return BagMetadata(
        topics=topics,
        files=[FileMetadata(path.name, start, duration, total)],
        starting_time_ns=start,
        duration_ns=duration,
        message_count=total,
        custom_data=rosbag2_custom_data(reader.iter_metadata()),
    )
