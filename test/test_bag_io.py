"""Bag writing, reading, metadata and recovery, without ROS processes (round-trip tests)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message
from recorder_support import assert_same, index_of, make_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from synthetic_bags import write_synthetic_bag

from omni_humanoid_core.param_schema import ParameterError
from omni_humanoid_ros.topics import (
    ALL_TOPICS,
    GOAL_POINT,
    GROUND_TRUTH,
    WHEEL_CMD,
    Topic,
    message_class,
)
from omni_humanoid_tools.analysis.metrics import compute_metrics
from omni_humanoid_tools.analysis.report import analyze
from omni_humanoid_tools.analysis.run_data import load_run
from omni_humanoid_tools.bag.cdr_length import CdrMeasurer
from omni_humanoid_tools.bag.message_definitions import (
    DELIMITER,
    find_interface_file,
    full_text,
    parse_full_text,
)
from omni_humanoid_tools.bag.metadata import (
    QosSpec,
    qos_profiles_yaml,
    read_metadata,
)
from omni_humanoid_tools.bag.reader import BagReader, storage_order
from omni_humanoid_tools.bag.recovery import recover
from omni_humanoid_tools.bag.scan import scan_mcap
from omni_humanoid_tools.bag.writer import BagWriter
from omni_humanoid_tools.config import RecorderConfig
from omni_humanoid_tools.errors import (
    BagExistsError,
    BagInputError,
    CdrError,
    MessageDefinitionError,
    NotABagError,
)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
GARBAGE = bytes(range(0xA0, 0xB3))  # 19 stale bytes past the CDR end
TOPICS_BY_TYPE = {t.type: t for t in ALL_TOPICS}
# C strings: no NUL; UTF-8: no lone surrogates (category Cs cannot be encoded).
#: (topic, message index, log time ns) of a message written.
Sent = tuple[str, int, int]
ROS_TEXT = st.text(st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)),
                   max_size=9)


def _msg(type_name: str) -> str:
    return find_interface_file(type_name).read_text()


def test_full_text_has_rosbag2_layout() -> None:
    expected = (
        _msg("geometry_msgs/msg/PointStamped")
        + "\n" + DELIMITER + "MSG: geometry_msgs/Point\n" + _msg("geometry_msgs/msg/Point")
        + "\n" + DELIMITER + "MSG: std_msgs/Header\n" + _msg("std_msgs/msg/Header")
        + "\n" + DELIMITER + "MSG: builtin_interfaces/Time\n" + _msg("builtin_interfaces/msg/Time")
    )
    assert full_text("geometry_msgs/msg/PointStamped") == expected


@pytest.mark.parametrize("type_name", sorted(TOPICS_BY_TYPE))
def test_full_text_lists_each_dependency_once(type_name: str) -> None:
    text = full_text(type_name)
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert len(headers) == len(set(headers))
    assert len(parse_full_text(type_name, text)) == len(headers) + 1


def _measurer(type_name: str) -> CdrMeasurer:
    return CdrMeasurer(type_name, parse_full_text(type_name, full_text(type_name)))


@pytest.mark.parametrize("type_name", sorted(TOPICS_BY_TYPE))
def test_cdr_length_cuts_stale_bytes(type_name: str) -> None:
    topic = TOPICS_BY_TYPE[type_name]
    original = make_message(topic, 3)
    exact = _measurer(type_name).length(serialize_message(original) + GARBAGE)
    data = (serialize_message(original) + GARBAGE)[:exact]
    assert_same(TYPESTORE.deserialize_cdr(data, type_name), original)
    assert_same(deserialize_message(data, message_class(type_name)), original)
    with pytest.raises(CdrError):
        _measurer(type_name).length(data[: exact - 1])


INNER = "uint16 x\nstring s\nfloat64 y\n"
NESTED = ("uint8 a\nInner[2] pair\nstring[2] labels\nInner[] items\nint16[] shorts\n"
          "float64 tail\n")
NESTED_STORE = get_typestore(Stores.ROS2_JAZZY)
NESTED_STORE.register({**get_types_from_msg(INNER, "test_msgs/msg/Inner"),
                       **get_types_from_msg(NESTED, "test_msgs/msg/Nested")})


@settings(max_examples=80, deadline=None)
@given(a=st.integers(0, 255), strings=st.lists(ROS_TEXT, min_size=5, max_size=5),
       items=st.lists(st.tuples(st.integers(0, 65535), ROS_TEXT), max_size=3),
       shorts=st.lists(st.integers(-32768, 32767), max_size=4))
def test_cdr_length_of_nested_fixed_arrays_and_sequences(
        a: int, strings: list[str], items: list[tuple[int, str]], shorts: list[int]) -> None:
    """The flat plan (runs of fixed fields, inlined nested messages and fixed arrays) on a
    type that has each: the exact length rosbags' serializer gives, at any alignment."""
    inner = NESTED_STORE.types["test_msgs/msg/Inner"]
    msg = NESTED_STORE.types["test_msgs/msg/Nested"](
        a=a, pair=[inner(x=1, s=strings[0], y=0.5), inner(x=2, s=strings[1], y=1.5)],
        labels=strings[2:4], items=[inner(x=x, s=text, y=2.5) for x, text in items],
        shorts=np.array(shorts, dtype=np.int16), tail=float(len(strings[4])))
    data = NESTED_STORE.serialize_cdr(msg, "test_msgs/msg/Nested")
    types = parse_full_text("test_msgs/msg/Nested",
                            f"{NESTED}{DELIMITER}MSG: test_msgs/Inner\n{INNER}")
    measurer = CdrMeasurer("test_msgs/msg/Nested", types)
    assert measurer.length(bytes(data) + GARBAGE) == len(data)
    with pytest.raises(CdrError):
        measurer.length(bytes(data)[:-1])


def test_a_type_that_contains_itself_is_refused() -> None:
    types = parse_full_text("test_msgs/msg/Loop", "test_msgs/Loop[2] again\n")
    with pytest.raises(MessageDefinitionError, match="contains itself"):
        CdrMeasurer("test_msgs/msg/Loop", types)


def test_rosbags_rejects_untrimmed_buffers() -> None:
    """Why the writer trims: rosbags refuses more than 3 bytes past the CDR end."""
    topic = TOPICS_BY_TYPE["sensor_msgs/msg/JointState"]
    with pytest.raises(SerdeError):
        TYPESTORE.deserialize_cdr(serialize_message(make_message(topic, 1)) + GARBAGE, topic.type)


@settings(max_examples=60, deadline=None)
@given(
    names=st.lists(ROS_TEXT, max_size=5),
    position=st.lists(st.floats(allow_nan=False), max_size=5),
    effort=st.lists(st.floats(allow_nan=False), max_size=3),
    frame=ROS_TEXT,
)
def test_cdr_length_of_random_joint_states(
    names: list[str], position: list[float], effort: list[float], frame: str
) -> None:
    cls = message_class("sensor_msgs/msg/JointState")
    msg = cls(name=names, position=position, effort=effort)
    msg.header.frame_id = frame
    data = serialize_message(msg)
    exact = _measurer("sensor_msgs/msg/JointState").length(data + GARBAGE)
    assert exact <= len(data)
    back = TYPESTORE.deserialize_cdr(data[:exact], "sensor_msgs/msg/JointState")
    assert list(back.name) == names and list(back.effort) == effort
    assert back.header.frame_id == frame


def _write_all_topics(bag_dir: Path, per_topic: int) -> dict[str, list[object]]:
    """A bag with ``per_topic`` known messages on every topic, stored with stale bytes."""
    sent: dict[str, list[object]] = {}
    with BagWriter(bag_dir, custom_data={"controller": "unit"}) as bag:
        for topic in ALL_TOPICS:
            bag.add_topic(topic.name, topic.type, qos_profiles_yaml([QosSpec(depth=7)]))
        time_ns = 1_000_000_000
        for index in range(per_topic):
            for topic in ALL_TOPICS:
                msg = make_message(topic, index)
                sent.setdefault(topic.name, []).append(msg)
                bag.write(topic.name, serialize_message(msg) + GARBAGE, time_ns, time_ns - 5)
                time_ns += 1_000
    return sent


def _check_readback(bag_path: Path, sent: dict[str, list[object]]) -> None:
    got: dict[str, list[object]] = {}
    with BagReader(bag_path) as bag:
        for item in bag.messages():
            got.setdefault(item.topic, []).append(item.message)
    with RosbagsReader(bag_path) as reader:
        via_rosbags: dict[str, list[object]] = {}
        for connection, _, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
            via_rosbags.setdefault(connection.topic, []).append(msg)
    for topic_name, originals in sent.items():
        for decoded_list in (got[topic_name], via_rosbags[topic_name]):
            assert len(decoded_list) == len(originals), topic_name
            for decoded, original in zip(decoded_list, originals, strict=True):
                assert_same(decoded, original, topic_name)


def test_round_trip_every_topic_in_every_reader(tmp_path: Path) -> None:
    bag_dir = tmp_path / "bag"
    sent = _write_all_topics(bag_dir, per_topic=4)
    _check_readback(bag_dir, sent)
    _check_readback(bag_dir / "bag_0.mcap", sent)  # rosbags reads a bare .mcap too


def test_metadata_matches_mcap(tmp_path: Path) -> None:
    bag_dir = tmp_path / "bag"
    _write_all_topics(bag_dir, per_topic=3)
    meta = read_metadata(bag_dir)
    raw = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert raw["version"] == 9 and raw["storage_identifier"] == "mcap"
    assert raw["ros_distro"] == "jazzy" and raw["custom_data"] == {"controller": "unit"}
    assert raw["compression_format"] == "" and raw["compression_mode"] == ""
    assert raw["relative_file_paths"] == ["bag_0.mcap"]
    raw_topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
                  for t in raw["topics_with_message_count"]}
    with open(bag_dir / "bag_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        assert meta.message_count == stats.message_count == 3 * len(ALL_TOPICS)
        assert meta.starting_time_ns == stats.message_start_time
        assert meta.duration_ns == stats.message_end_time - stats.message_start_time
        assert meta.files[0].message_count == stats.message_count
        for channel_id, channel in summary.channels.items():
            entry = meta.topic(channel.topic)
            assert entry is not None
            assert entry.message_count == stats.channel_message_counts[channel_id]
            assert channel.message_encoding == "cdr"
            assert channel.metadata["offered_qos_profiles"] == entry.offered_qos_profiles
            # v9: a nested list in metadata.yaml, the same list as a YAML string in the MCAP.
            nested = raw_topics[channel.topic]["offered_qos_profiles"]
            assert isinstance(nested, list) and nested[0]["depth"] == 7
            assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == nested
            assert channel.metadata["topic_type_hash"] == entry.type_description_hash
            assert entry.type_description_hash.startswith("RIHS01_")
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "ros2msg" and schema.name == entry.type
            assert schema.data.decode() == full_text(entry.type)
        rosbag2_records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    final = yaml.safe_load(rosbag2_records[-1].metadata["serialized_metadata"])
    assert final["message_count"] == meta.message_count


def test_qos_string_is_rosbag2_v9() -> None:
    text = qos_profiles_yaml([QosSpec(depth=5, reliability="best_effort", deadline_ns=1_500)])
    assert "\n" in text and not text.endswith("\n")
    (profile,) = yaml.safe_load(text)
    assert profile == {
        "history": "keep_last", "depth": 5, "reliability": "best_effort",
        "durability": "volatile", "deadline": {"sec": 0, "nsec": 1500},
        "lifespan": {"sec": 9223372036, "nsec": 854775807}, "liveliness": "automatic",
        "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
        "avoid_ros_namespace_conventions": False,
    }


def test_existing_directory_is_refused(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep.txt").write_text("precious")
    with pytest.raises(BagExistsError, match="already exists"):
        BagWriter(tmp_path / "bag").open()
    assert (tmp_path / "bag" / "keep.txt").read_text() == "precious"


def test_reader_explains_missing_bag(tmp_path: Path) -> None:
    with pytest.raises(NotABagError, match="does not exist"):
        BagReader(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(NotABagError, match="not a bag"):
        BagReader(tmp_path / "empty")


def _torn_bag(tmp_path: Path, topic: Topic, flushed: int, unflushed: int) -> Path:
    """A bag as a killed recorder leaves it: flushed chunks, a torn chunk, no metadata."""
    bag_dir = tmp_path / "torn"
    bag = BagWriter(bag_dir, custom_data={"controller": "killed"}).open()
    bag.add_topic(topic.name, topic.type, qos_profiles_yaml([QosSpec()]))
    for index in range(flushed):
        bag.write(topic.name, serialize_message(make_message(topic, index)), 10 + index)
        if index % 10 == 9:
            bag.flush()
    bag.flush()
    whole = bag.mcap_path.stat().st_size
    for index in range(flushed, flushed + unflushed):
        bag.write(topic.name, serialize_message(make_message(topic, index)), 10 + index)
    bag.flush()  # the last chunk reaches the file; the "kill" then tears it in the middle
    os.truncate(bag.mcap_path, (whole + bag.mcap_path.stat().st_size) // 2)
    return bag_dir


def test_recover_a_torn_bag(tmp_path: Path) -> None:
    bag_dir = _torn_bag(tmp_path, GOAL_POINT, flushed=30, unflushed=7)
    assert not (bag_dir / "metadata.yaml").exists()
    assert not scan_mcap(bag_dir / "torn_0.mcap").complete
    with pytest.raises(NotABagError, match="recover"):
        BagReader(bag_dir).open()
    report = recover(bag_dir)
    assert not report.was_complete and report.messages == 30 and report.discarded_bytes > 0
    meta = read_metadata(bag_dir)
    assert meta.custom_data == {"controller": "killed"} and meta.message_count == 30
    with RosbagsReader(bag_dir) as reader:
        indices = [index_of(TYPESTORE.deserialize_cdr(raw, c.msgtype))
                   for c, _, raw in reader.messages()]
    assert indices == list(range(30))
    assert sorted(p.name for p in bag_dir.iterdir()) == ["metadata.yaml", "torn_0.mcap"]
    assert recover(bag_dir).was_complete  # running it again only rewrites metadata.yaml


# --- Split bags (ros2 bag record --max-bag-size / --max-bag-duration) ---------------------

SPLIT_TOPICS = (WHEEL_CMD, GROUND_TRUTH, GOAL_POINT)
SPLIT_START_NS = 1_000_000_000


def _write_split_bag(bag: BagWriter, first: int, count: int, step_ns: int) -> list[Sent]:
    """Messages ``first``..``first+count-1``, round robin over SPLIT_TOPICS, ``step_ns`` apart;
    message k has index k (its header seconds) and log time SPLIT_START_NS + k * step_ns."""
    sent = []
    for k in range(first, first + count):
        topic = SPLIT_TOPICS[k % len(SPLIT_TOPICS)]
        log_ns = SPLIT_START_NS + k * step_ns
        bag.write(topic.name, serialize_message(make_message(topic, k)), log_ns)
        sent.append((topic.name, k, log_ns))
    return sent


def _open_split_bag(bag_dir: Path, **limits: Any) -> BagWriter:
    """An open writer with SPLIT_TOPICS registered, 4 KiB chunks."""
    bag = BagWriter(bag_dir, chunk_size=4096, custom_data={"controller": "split"}, **limits)
    bag.open()
    for topic in SPLIT_TOPICS:
        bag.add_topic(topic.name, topic.type, qos_profiles_yaml([QosSpec()]))
    return bag


def _read_back(bag_path: Path) -> list[list[Sent]]:
    """(topic, index, log time) of every message, as BagReader and as rosbags read them."""
    with BagReader(bag_path) as bag:
        ours = [(m.topic, index_of(m.message), m.log_time_ns) for m in bag.messages()]
    with RosbagsReader(bag_path) as reader:
        theirs = [(c.topic, index_of(TYPESTORE.deserialize_cdr(raw, c.msgtype)), log_ns)
                  for c, log_ns, raw in reader.messages()]
    return [ours, theirs]


def _check_split_bag(bag_dir: Path, sent: list[Sent]) -> list[Path]:
    """Every file complete and standalone, metadata.yaml listing them as rosbag2 does, counts
    adding up, every message read back once and in order; returns the files."""
    paths = sorted(bag_dir.glob("*.mcap"), key=lambda p: storage_order(p.name))
    names = [p.name for p in paths]
    assert names == [f"{bag_dir.name}_{k}.mcap" for k in range(len(paths))]
    raw = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert raw["relative_file_paths"] == names
    assert [f["path"] for f in raw["files"]] == names
    meta = read_metadata(bag_dir)
    per_topic: dict[str, int] = {}
    for path, info in zip(paths, meta.files, strict=True):
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        assert info.message_count == stats.message_count > 0
        assert info.starting_time_ns == stats.message_start_time
        assert info.duration_ns == stats.message_end_time - stats.message_start_time
        assert sorted(ch.topic for ch in summary.channels.values()) == sorted(
            t.name for t in SPLIT_TOPICS)  # each file registers every topic itself
        assert {s.name for s in summary.schemas.values()} == {t.type for t in SPLIT_TOPICS}
        for channel_id, count in stats.channel_message_counts.items():
            topic = summary.channels[channel_id].topic
            per_topic[topic] = per_topic.get(topic, 0) + count
        with RosbagsReader(path) as alone:  # a bare file opens on its own
            assert alone.message_count == info.message_count
    assert sum(f.message_count for f in meta.files) == meta.message_count == len(sent)
    expected = {t.name: sum(1 for s in sent if s[0] == t.name) for t in SPLIT_TOPICS}
    assert per_topic == expected
    assert {t.name: t.message_count for t in meta.topics} == expected
    assert meta.starting_time_ns == sent[0][2] and meta.custom_data == {"controller": "split"}
    assert meta.duration_ns == sent[-1][2] - sent[0][2]
    for got in _read_back(bag_dir):
        assert got == sent
    return paths


def test_split_by_size(tmp_path: Path) -> None:
    """rosbag2's rule: a message starts a new file once the current one holds max_bag_size
    bytes (what the file holds: closed chunks, as rosbag2's MCAP storage counts it)."""
    max_size = 16384
    bag_dir = tmp_path / "sized"
    bag = _open_split_bag(bag_dir, max_bag_size=max_size)
    sent = _write_split_bag(bag, 0, 600, 1_000_000)
    bag.close()
    paths = _check_split_bag(bag_dir, sent)
    sizes = [p.stat().st_size for p in paths]
    print(f"split by size: {len(paths)} files of {sizes} bytes for {len(sent)} messages")
    assert len(paths) >= 5
    for path in paths[:-1]:  # it reached the size with its last chunk, and not before
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        ends = [c.chunk_start_offset + c.chunk_length + c.message_index_length for c in chunks]
        before = ends[-2] if len(ends) > 1 else chunks[0].chunk_start_offset
        assert before < max_size <= ends[-1], path.name


def test_split_by_duration(tmp_path: Path) -> None:
    """rosbag2's rule: a message logged more than max_bag_duration after the current file's
    first starts a new file. 100 messages 0.1 s apart from t = 1 s, files of 3 s."""
    bag_dir = tmp_path / "timed"
    bag = _open_split_bag(bag_dir, max_bag_duration_s=3.0)
    sent = _write_split_bag(bag, 0, 100, 100_000_000)
    bag.close()
    _check_split_bag(bag_dir, sent)
    files = read_metadata(bag_dir).files
    assert [f.message_count for f in files] == [31, 31, 31, 7]
    assert [f.starting_time_ns for f in files] == [
        1_000_000_000, 4_100_000_000, 7_200_000_000, 10_300_000_000]
    assert [f.duration_ns for f in files] == [3_000_000_000] * 3 + [600_000_000]


def test_split_bag_without_metadata_reads_the_same(tmp_path: Path) -> None:
    bag_dir = tmp_path / "timed"
    bag = _open_split_bag(bag_dir, max_bag_duration_s=3.0)
    sent = _write_split_bag(bag, 0, 100, 100_000_000)
    bag.close()
    written = read_metadata(bag_dir)
    (bag_dir / "metadata.yaml").unlink()
    with BagReader(bag_dir) as reader:
        rebuilt = reader.metadata()
        assert [(m.topic, index_of(m.message), m.log_time_ns) for m in reader.messages()] == sent
    assert rebuilt == written


def test_split_size_below_rosbag2_minimum_is_refused(tmp_path: Path) -> None:
    with pytest.raises(BagInputError, match="at least 1024"):
        BagWriter(tmp_path / "bag", max_bag_size=1023)
    with pytest.raises(ParameterError, match="max_bag_size"):
        RecorderConfig(output=str(tmp_path / "bag"), max_bag_size=100)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("damage", ["torn chunk", "empty last file"])
def test_recover_a_split_bag(tmp_path: Path, damage: str) -> None:
    """A recorder killed while writing file 3: files 0-2 are complete and kept as they are,
    the last one is rebuilt from its flushed chunks, metadata.yaml lists all four."""
    bag_dir = tmp_path / "killed"
    bag = _open_split_bag(bag_dir, max_bag_duration_s=3.0)
    sent = _write_split_bag(bag, 0, 100, 100_000_000)  # files 0-2, and 93..99 in file 3
    bag.flush()
    last = bag.mcap_path
    whole = last.stat().st_size
    _write_split_bag(bag, 100, 10, 100_000_000)  # still file 3; flushed, then torn
    bag.flush()
    if damage == "torn chunk":
        os.truncate(last, (whole + last.stat().st_size) // 2)
    else:  # killed at the split, before the new file's first flush
        os.truncate(last, 0)
        sent = sent[:93]
    complete = sorted(bag_dir.glob("killed_[012].mcap"))
    before = [_sha(p) for p in complete]
    assert not (bag_dir / "metadata.yaml").exists()
    with pytest.raises(NotABagError, match="recover"):
        BagReader(bag_dir).open()

    report = recover(bag_dir)
    assert report.repaired == (last,) and report.messages == len(sent)
    assert [_sha(p) for p in complete] == before  # the finished files are not touched
    meta = read_metadata(bag_dir)
    assert meta.relative_file_paths == [f"killed_{k}.mcap" for k in range(4)]
    assert [f.message_count for f in meta.files] == [31, 31, 31, 7 if damage == "torn chunk"
                                                     else 0]
    assert meta.custom_data == {"controller": "split"} and meta.message_count == len(sent)
    for got in _read_back(bag_dir):
        assert got == sent
    assert sorted(p.name for p in bag_dir.iterdir()) == [
        "killed_0.mcap", "killed_1.mcap", "killed_2.mcap", "killed_3.mcap", "metadata.yaml"]
    print(f"recover ({damage}): {report.summary()}")
    again = recover(bag_dir)  # running it again only rewrites metadata.yaml
    assert again.was_complete and read_metadata(bag_dir) == meta


def test_analyze_reads_a_split_bag(tmp_path: Path) -> None:
    """`omni-humanoid analyze` gives a split bag the metrics of the same run in one file."""
    whole, split = tmp_path / "whole", tmp_path / "split"
    write_synthetic_bag(whole, controller="cascade")
    write_synthetic_bag(split, controller="cascade", max_bag_duration_s=5.0)
    assert len(read_metadata(split).files) == 5
    expected = compute_metrics(load_run(whole))
    got = analyze(split)
    assert got["bag"] == "split" and expected["bag"] == "whole"
    assert {**got, "bag": "whole"} == expected
