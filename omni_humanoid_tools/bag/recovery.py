"""Repairing a bag whose recorder died (SIGKILL, power loss) before finishing it.

Such a bag has no metadata.yaml, and the MCAP file being written has no summary or footer and
may end in a torn record; in a split bag the files before it were finished and are complete.
:func:`recover` takes every ``.mcap`` file of the directory in rosbag2's order
(``<name>_0.mcap``, ``<name>_1.mcap``, ...). A complete file (footer present, every record
whole and CRC-valid) is kept as it is. A damaged one is rewritten from its whole records
(:func:`omni_humanoid_tools.bag.scan.scan_mcap`): the same schemas, channels (QoS metadata
included), messages and times, plus a valid summary, and ``custom_data`` from the
``rosbag2`` metadata record the writer stores when it opens a file. Then metadata.yaml is
written, listing every file.

A damaged file is first renamed to ``<name>.mcap.damaged`` and deleted only once the new file
is complete, so an interrupted recovery can simply be run again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from omni_humanoid_tools.bag.mcap_file import McapBagFile
from omni_humanoid_tools.bag.metadata import (
    METADATA_FILE,
    BagMetadata,
    combine_files,
    write_metadata,
)
from omni_humanoid_tools.bag.reader import BagReader, rosbag2_custom_data, storage_order
from omni_humanoid_tools.bag.scan import McapScan, scan_mcap
from omni_humanoid_tools.errors import NotABagError

DAMAGED_SUFFIX = ".damaged"


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` did."""

    bag_dir: Path
    mcap_paths: tuple[Path, ...]  # every storage file of the bag, in order
    repaired: tuple[Path, ...]  # the files that were rewritten
    messages: int  # messages in the recovered bag
    discarded_bytes: int  # bytes of torn or damaged records dropped (bytes)
    problem: str  # a damaged record that ended a scan early, if any
    metadata: BagMetadata

    @property
    def was_complete(self) -> bool:
        """Every MCAP file already had its footer; only metadata.yaml was written."""
        return not self.repaired

    def summary(self) -> str:
        """One line for the CLI."""
        files = len(self.mcap_paths)
        if self.was_complete:
            what = "MCAP file was" if files == 1 else f"all {files} MCAP files were"
            return f"{self.bag_dir}: {what} complete; wrote {METADATA_FILE}"
        extra = f" ({self.problem})" if self.problem else ""
        where = "" if files == 1 else (
            f" in {files} files (repaired {', '.join(p.name for p in self.repaired)})")
        return (
            f"{self.bag_dir}: recovered {self.messages} messages on "
            f"{len(self.metadata.topics)} topics{where}, "
            f"dropped {self.discarded_bytes} bytes{extra}"
        )


def _storage_paths(bag_dir: Path) -> list[Path]:
    """The bag's ``.mcap`` files, in order; a ``.damaged`` one stands for its repaired file."""
    names = {p.name for p in bag_dir.glob("*.mcap")}
    names |= {p.name[: -len(DAMAGED_SUFFIX)] for p in bag_dir.glob(f"*.mcap{DAMAGED_SUFFIX}")}
    if not names:
        raise NotABagError(f"{bag_dir} is not a bag: it holds no .mcap file")
    return [bag_dir / name for name in sorted(names, key=storage_order)]


def _rewrite(scan: McapScan, target: Path) -> BagMetadata:
    out = McapBagFile(target, custom_data=rosbag2_custom_data(scan.metadata))
    try:
        topics: dict[int, str] = {}
        for channel_id, channel in sorted(scan.channels.items()):
            schema = scan.schemas.get(channel.schema_id)
            if schema is None:
                continue  # a channel whose schema was lost cannot be decoded: drop it
            out.add_topic(
                channel.topic,
                schema.name,
                channel.metadata.get("offered_qos_profiles", ""),
                schema_text=schema.data.decode("utf-8"),
                type_description_hash=channel.metadata.get("topic_type_hash", ""),
            )
            topics[channel_id] = channel.topic
        for message in scan.messages:
            topic = topics.get(message.channel_id)
            if topic is not None:
                out.write(
                    topic, message.data, message.log_time, message.publish_time, message.sequence
                )
    finally:
        meta = out.close()
    return meta


def _repair(path: Path) -> McapScan | None:
    """Make ``path`` a complete MCAP file; the scan of its damaged original, None if complete."""
    damaged = path.with_name(path.name + DAMAGED_SUFFIX)
    if not damaged.exists():
        if scan_mcap(path, keep_messages=False).complete:
            return None
        os.replace(path, damaged)
    elif path.exists():
        path.unlink()  # the partial output of an interrupted recovery
    scan = scan_mcap(damaged)
    try:
        _rewrite(scan, path)
    except BaseException:
        path.unlink(missing_ok=True)
        os.replace(damaged, path)
        raise
    damaged.unlink()
    return scan


def recover(bag_dir: str | Path) -> RecoveryReport:
    """Make a bag whose recorder was killed readable again.

    Args:
        bag_dir: the bag directory.

    Returns:
        What was recovered.

    Raises:
        NotABagError: no such directory, or it holds no MCAP file.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise NotABagError(f"{bag_dir} is not a directory")
    paths = _storage_paths(bag_dir)
    repaired: list[Path] = []
    discarded = 0
    problems: list[str] = []
    for path in paths:
        scan = _repair(path)
        if scan is not None:
            repaired.append(path)
            discarded += scan.file_bytes - scan.readable_bytes
            problems += [f"{path.name}: {scan.problem}"] if scan.problem else []
    parts = []
    for path in paths:
        with BagReader(path) as storage:
            parts.append(storage.metadata())
    meta = combine_files(parts)
    write_metadata(bag_dir, meta)
    return RecoveryReport(
        bag_dir, tuple(paths), tuple(repaired), meta.message_count, discarded,
        "; ".join(problems), meta,
    )
