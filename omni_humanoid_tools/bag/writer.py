"""Writing rosbag2-compatible MCAP bags (no rclpy needed), split into files like rosbag2.

A bag is a directory holding ``metadata.yaml`` and its storage files ``<dir name>_0.mcap``,
``<dir name>_1.mcap``, ... (:class:`omni_humanoid_tools.bag.mcap_file.McapBagFile`), each a
complete MCAP file of its own. Without splitting there is one file. With
``max_bag_size`` or ``max_bag_duration_s``, a message starts a new file, as in rosbag2's
``SequentialWriter``, when the current file already holds ``max_bag_size`` bytes, or when
its log time is more than ``max_bag_duration_s`` after the current file's earliest one
(``ros2 bag record --max-bag-size`` / ``--max-bag-duration``). metadata.yaml lists every
file with its start, duration and message count.

Example:
    >>> import tempfile
    >>> from omni_humanoid_tools.bag.metadata import QosSpec, qos_profiles_yaml
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     with BagWriter(Path(tmp) / "bag", max_bag_duration_s=1.0) as bag:
    ...         bag.add_topic("/chatter", "std_msgs/msg/String", qos_profiles_yaml([QosSpec()]))
    ...         for second in range(4):
    ...             bag.write("/chatter", bytes.fromhex("000100000300000068690000"),
    ...                       second * 700_000_000)
    ...     meta = bag.close()
    >>> meta.message_count, [(f.path, f.message_count) for f in meta.files]
    (4, [('bag_0.mcap', 2), ('bag_1.mcap', 2)])
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from omni_humanoid_tools.bag.mcap_file import DEFAULT_CHUNK_SIZE, McapBagFile, compression_type
from omni_humanoid_tools.bag.message_definitions import full_text, type_hash
from omni_humanoid_tools.bag.metadata import BagMetadata, combine_files, write_metadata
from omni_humanoid_tools.errors import BagError, BagExistsError, BagInputError

#: The smallest ``max_bag_size`` rosbag2's MCAP storage accepts (bytes); 0 turns splitting off.
MIN_SPLIT_SIZE = 1024


@dataclass(frozen=True)
class _TopicSpec:
    """What every storage file registers for a topic."""

    name: str
    type_name: str
    offered_qos_profiles: str
    schema_text: str
    type_description_hash: str


class BagWriter:
    """A rosbag2 bag directory being written: ``metadata.yaml`` plus its MCAP files.

    Use it as a context manager, or call :meth:`open` and :meth:`close`. ``metadata.yaml`` is
    written by :meth:`close`; a bag whose writer died before that can be repaired with
    :func:`omni_humanoid_tools.bag.recovery.recover`.

    Args:
        bag_dir: the directory to create; it must not exist (bags are never overwritten),
            its parent is created if needed.
        chunk_size: MCAP chunk size (bytes).
        compression: MCAP chunk compression: ``none``, ``lz4`` or ``zstd``.
        custom_data: free key/value strings stored in the metadata (e.g. ``controller``).
        max_bag_size: start a new file once the current one holds this many bytes
            (closed chunks, as rosbag2's MCAP storage counts them); 0: no split by size.
        max_bag_duration_s: start a new file for a message logged more than this after the
            current file's earliest message (s); 0: no split by time.

    Raises:
        BagInputError: unknown compression, a negative limit, or a ``max_bag_size`` below
            :data:`MIN_SPLIT_SIZE`.
    """

    def __init__(
        self,
        bag_dir: Path,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "none",
        custom_data: Mapping[str, str] | None = None,
        max_bag_size: int = 0,
        max_bag_duration_s: float = 0.0,
    ) -> None:
        compression_type(compression)
        if max_bag_size < 0 or 0 < max_bag_size < MIN_SPLIT_SIZE:
            raise BagInputError(
                f"max_bag_size must be 0 (no splitting) or at least {MIN_SPLIT_SIZE} bytes, "
                f"got {max_bag_size}")
        if max_bag_duration_s < 0:
            raise BagInputError(f"max_bag_duration_s must not be negative: {max_bag_duration_s}")
        self.bag_dir = Path(bag_dir)
        self._chunk_size = chunk_size
        self._compression = compression
        self._custom_data = dict(custom_data or {})
        self._max_size = max_bag_size
        self._max_duration_ns = round(max_bag_duration_s * 1e9)
        self._topics: dict[str, _TopicSpec] = {}
        self._file: McapBagFile | None = None
        self._finished: list[BagMetadata] = []  # the closed files, in order
        self._finished_messages = 0
        self._finished_trimmed = 0
        self._metadata: BagMetadata | None = None

    @property
    def mcap_path(self) -> Path:
        """The file being written: ``<bag_dir>/<bag_dir name>_<index>.mcap``, as rosbag2 names
        them (``_0`` until the first split)."""
        return self._storage_path(len(self._finished))

    def _storage_path(self, index: int) -> Path:
        return self.bag_dir / f"{self.bag_dir.name}_{index}.mcap"

    def open(self) -> BagWriter:
        """Create the directory and the first MCAP file.

        Raises:
            BagExistsError: the directory already exists.
            BagInputError: the parent path cannot hold a directory.
        """
        try:
            self.bag_dir.parent.mkdir(parents=True, exist_ok=True)
            self.bag_dir.mkdir()
        except FileExistsError:
            raise BagExistsError(
                f"bag directory {self.bag_dir} already exists; refusing to overwrite it"
            ) from None
        except OSError as exc:
            raise BagInputError(f"cannot create bag directory {self.bag_dir}: {exc}") from None
        self._file = self._new_file()
        return self

    def _new_file(self) -> McapBagFile:
        storage = McapBagFile(
            self.mcap_path,
            chunk_size=self._chunk_size,
            compression=self._compression,
            custom_data=self._custom_data,
        )
        for spec in self._topics.values():
            storage.add_topic(
                spec.name, spec.type_name, spec.offered_qos_profiles,
                schema_text=spec.schema_text, type_description_hash=spec.type_description_hash,
            )
        return storage

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def _current(self) -> McapBagFile:
        if self._file is None:
            raise BagError(f"bag {self.bag_dir} is not open")
        return self._file

    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: str,
        *,
        schema_text: str | None = None,
        type_description_hash: str | None = None,
    ) -> None:
        """Register a topic in the current file and every later one.

        Args:
            name: topic name, e.g. ``/sim/ground_truth``.
            type_name: ``pkg/msg/Type``.
            offered_qos_profiles: the rosbag2 QoS YAML string
                (:func:`omni_humanoid_tools.bag.metadata.qos_profiles_yaml`).
            schema_text: the ``ros2msg`` full text; by default built from the installed
                ``.msg`` files.
            type_description_hash: ``RIHS01_...``; by default from the installed ``.json``.

        Raises:
            BagError: the bag is not open.
            BagInputError: the topic is already registered.
            MessageDefinitionError: no definition is given and none is installed.
        """
        storage = self._current
        if name in self._topics:
            raise BagInputError(f"topic {name!r} is registered twice")
        spec = _TopicSpec(
            name, type_name, offered_qos_profiles,
            full_text(type_name) if schema_text is None else schema_text,
            type_hash(type_name) if type_description_hash is None else type_description_hash,
        )
        storage.add_topic(
            name, type_name, offered_qos_profiles,
            schema_text=spec.schema_text, type_description_hash=spec.type_description_hash,
        )
        self._topics[name] = spec

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
        sequence: int | None = None,
    ) -> None:
        """Append one serialized message, first starting a new file if a limit is reached.

        See :meth:`omni_humanoid_tools.bag.mcap_file.McapBagFile.write` for the arguments.
        """
        if self._should_split(log_time_ns):
            self._split()
        self._current.write(topic, data, log_time_ns, publish_time_ns, sequence)

    def _should_split(self, log_time_ns: int) -> bool:
        """rosbag2's rule, checked before each message; never for an empty file."""
        storage = self._current
        start = storage.start_ns
        if start is None:
            return False
        if self._max_size and storage.size_bytes >= self._max_size:
            return True
        return bool(self._max_duration_ns) and log_time_ns - start > self._max_duration_ns

    def _split(self) -> None:
        """Finish the current file (its record holds the bag so far) and open the next."""
        storage = self._current
        finished = storage.close(self.metadata())
        self._finished.append(finished)
        self._finished_messages += finished.message_count
        self._finished_trimmed += storage.trimmed_bytes
        self._file = self._new_file()

    @property
    def message_count(self) -> int:
        """Messages written so far, in every file."""
        return self._finished_messages + self._current.message_count

    @property
    def trimmed_bytes(self) -> int:
        """Bytes cut from buffers past their CDR end so far, in every file (bytes)."""
        return self._finished_trimmed + self._current.trimmed_bytes

    def metadata(self) -> BagMetadata:
        """The bag metadata of what has been written so far."""
        return combine_files(
            [*self._finished, self._current.metadata()], custom_data=self._custom_data)

    def flush(self) -> None:
        """Push everything written so far to the OS; see
        :meth:`omni_humanoid_tools.bag.mcap_file.McapBagFile.flush`. Earlier files are
        already complete."""
        self._current.flush()

    def close(self) -> BagMetadata:
        """Finish the current MCAP file and write ``metadata.yaml``; idempotent.

        Returns the final metadata.
        """
        if self._metadata is None:
            meta = self.metadata()
            self._current.close(meta)
            write_metadata(self.bag_dir, meta)
            self._metadata = meta
        return self._metadata
