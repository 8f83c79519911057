"""Repairing a bag whose recorder died (SIGKILL, power loss) before finishing it.

Such a bag's MCAP file has no summary or footer and may end in a torn record; its directory
may lack metadata.yaml. :func:`recover` reads every whole record (:func:`scan_mcap`), writes a
new MCAP file with the same schemas, channels (QoS metadata included), messages and times,
plus a valid summary, and then writes metadata.yaml. ``custom_data`` comes from the
``rosbag2`` metadata record the writer stores when it opens the file.

The damaged file is first renamed to ``<name>.mcap.damaged`` and deleted only once the new file
is complete, so an interrupted recovery can simply be run again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from omni_humanoid_tools.bag.metadata import METADATA_FILE, BagMetadata, write_metadata
from omni_humanoid_tools.bag.reader import BagReader, McapScan, locate_bag, scan_mcap
from omni_humanoid_tools.bag.writer import ROSBAG2_METADATA_RECORD, McapBagFile
from omni_humanoid_tools.errors import NotABagError

DAMAGED_SUFFIX = ".damaged"


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` did."""

    bag_dir: Path
    mcap_path: Path
    was_complete: bool  # the MCAP file already had its footer; only metadata.yaml was written
    messages: int  # messages in the recovered bag
    discarded_bytes: int  # bytes of torn or damaged records dropped (bytes)
    problem: str  # a damaged record that ended the scan early, if any
    metadata: BagMetadata

    def summary(self) -> str:
        """One line for the CLI."""
        if self.was_complete:
            return f"{self.bag_dir}: MCAP file was complete; wrote {METADATA_FILE}"
        extra = f" ({self.problem})" if self.problem else ""
        return (
            f"{self.bag_dir}: recovered {self.messages} messages on "
            f"{len(self.metadata.topics)} topics, dropped {self.discarded_bytes} bytes{extra}"
        )


def _custom_data(scan: McapScan) -> dict[str, str]:
    for record in reversed(scan.metadata):
        if record.name != ROSBAG2_METADATA_RECORD:
            continue
        try:
            loaded = yaml.safe_load(record.metadata.get("serialized_metadata", ""))
        except yaml.YAMLError:
            continue
        if isinstance(loaded, dict):
            return {str(k): str(v) for k, v in (loaded.get("custom_data") or {}).items()}
    return {}


def _find_mcap(bag_dir: Path) -> Path:
    damaged = sorted(bag_dir.glob(f"*.mcap{DAMAGED_SUFFIX}"))
    if damaged:  # a previous recovery was interrupted: its source is the damaged file
        return damaged[0].with_name(damaged[0].name[: -len(DAMAGED_SUFFIX)])
    try:
        return locate_bag(bag_dir).mcap_path
    except NotABagError:
        candidates = sorted(bag_dir.glob("*.mcap"))
        if len(candidates) != 1:
            raise
        return candidates[0]  # metadata.yaml is there but unreadable: rebuild it


def _rewrite(scan: McapScan, target: Path, custom_data: dict[str, str]) -> BagMetadata:
    out = McapBagFile(target, custom_data=custom_data)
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


def recover(bag_dir: str | Path) -> RecoveryReport:
    """Make a bag whose recorder was killed readable again.

    Args:
        bag_dir: the bag directory.

    Returns:
        What was recovered.

    Raises:
        NotABagError: no such directory, or it holds no (single) MCAP file.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise NotABagError(f"{bag_dir} is not a directory")
    mcap_path = _find_mcap(bag_dir)
    damaged = mcap_path.with_name(mcap_path.name + DAMAGED_SUFFIX)
    source = damaged if damaged.exists() else mcap_path
    scan = scan_mcap(source)
    if scan.complete and source == mcap_path:
        with BagReader(mcap_path) as bag:
            meta = bag.metadata()
        meta.custom_data = _custom_data(scan)
        write_metadata(bag_dir, meta)
        return RecoveryReport(
            bag_dir, mcap_path, True, meta.message_count, 0, "", meta
        )
    if source == mcap_path:
        os.replace(mcap_path, damaged)
    elif mcap_path.exists():
        mcap_path.unlink()  # the partial output of an interrupted recovery
    try:
        meta = _rewrite(scan, mcap_path, _custom_data(scan))
    except BaseException:
        mcap_path.unlink(missing_ok=True)
        os.replace(damaged, mcap_path)
        raise
    write_metadata(bag_dir, meta)
    damaged.unlink()
    return RecoveryReport(
        bag_dir,
        mcap_path,
        False,
        meta.message_count,
        scan.file_bytes - scan.readable_bytes,
        scan.problem,
        meta,
    )
