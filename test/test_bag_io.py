"""Bag writing, reading, metadata and recovery, without ROS processes (round-trip tests)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message
from recorder_support import assert_same, index_of, make_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from omni_humanoid_ros.topics import ALL_TOPICS, GOAL_POINT, Topic, message_class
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
from omni_humanoid_tools.bag.reader import BagReader, scan_mcap
from omni_humanoid_tools.bag.recovery import recover
from omni_humanoid_tools.bag.writer import BagWriter
from omni_humanoid_tools.errors import BagExistsError, CdrError, NotABagError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
GARBAGE = bytes(range(0xA0, 0xB3))  # 19 stale bytes past the CDR end
TOPICS_BY_TYPE = {t.type: t for t in ALL_TOPICS}
# C strings: no NUL; UTF-8: no lone surrogates (category Cs cannot be encoded).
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
