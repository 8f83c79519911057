"""The recorder as a real process: every type recorded and read back, no loss on a reliable
KEEP_ALL topic, a valid bag after SIGINT/SIGTERM, a bag split by size, recovery after SIGKILL,
no overwrite."""

from __future__ import annotations

import itertools
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import pytest
import yaml
from mcap.reader import make_reader
from recorder_support import WHEELS, assert_same, index_of, make_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.topics import (
    ALL_TOPICS,
    CLOCK,
    DIAGNOSTICS,
    GOAL_POINT,
    GROUND_TRUTH,
    JOINT_STATES,
    KNOWN_TOPICS,
    OBSERVER_ODOM,
    TF,
    TF_STATIC,
    WHEEL_CMD,
)
from omni_humanoid_tools.bag.metadata import read_metadata
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.bag.scan import scan_mcap
from omni_humanoid_tools.errors import NotABagError

pytestmark = pytest.mark.integration

SUPPORT = Path(__file__).with_name("recorder_support.py")
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
KNOWN = {t.name: t for t in KNOWN_TOPICS}
RELIABLE = {t.name for t in ALL_TOPICS if profile_for(t.qos).reliability.name == "RELIABLE"}
SHUTDOWN_LIMIT_S = 5.0
_domains = itertools.count()


@pytest.fixture
def ros_env() -> dict[str, str]:
    """An environment with a ROS domain of its own and localhost-only discovery."""
    domain = 100 + (os.getpid() * 7 + next(_domains)) % 131
    return dict(
        os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
    )


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str,
               state: Callable[[], str] = lambda: "") -> None:
    """Poll ``predicate`` until true; fail after ``timeout_s`` seconds, with ``state()``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}; {state()}")
        time.sleep(0.05)


class Publisher:
    """The stdin-driven publisher process of :mod:`recorder_support`."""

    def __init__(self, env: dict[str, str]) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(SUPPORT)], env=env, text=True,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        )
        self._lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, args=(self.proc.stdout,), daemon=True).start()

    def _read(self, stream: IO[str]) -> None:
        for line in stream:
            self._lines.put(line.strip())

    def command(self, line: str, reply: str, timeout_s: float = 60.0) -> None:
        """Send ``line`` and wait for the ``reply`` line."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                got = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                pytest.fail(f"publisher gave no {reply!r} to {line!r} in {timeout_s} s")
            if got == reply:
                return
            if got in ("timeout", "ready", "done") or got.startswith("Traceback"):
                pytest.fail(f"publisher answered {got!r} to {line!r}")

    def close(self) -> None:
        """Ask the publisher to quit; kill it if it does not within 10 s."""
        if self.proc.poll() is None:
            assert self.proc.stdin is not None
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
                self.proc.wait(timeout=10)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def publisher(ros_env: dict[str, str]) -> Iterator[Publisher]:
    pub = Publisher(ros_env)
    yield pub
    pub.close()


class Recorders:
    """Starts recorder processes; whatever still runs at teardown is killed."""

    def __init__(self, env: dict[str, str]) -> None:
        self.env = env
        self.procs: list[subprocess.Popen[str]] = []

    def start(self, bag_dir: Path, *extra: str, sim_time: bool = False) -> subprocess.Popen[str]:
        """A recorder (use_sim_time false unless ``sim_time``), logging to ``<bag_dir>.log``."""
        log = open(f"{bag_dir}.log", "w")  # noqa: SIM115 (closed once the child has it)
        cmd = [
            sys.executable, "-m", "omni_humanoid_tools.bag.recorder_node", "--ros-args",
            "-p", f"output:={bag_dir}", "-p", "flush_period_s:=0.2", *extra,
        ]
        if not sim_time:
            cmd += ["-p", "use_sim_time:=false"]
        proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                text=True)
        log.close()
        self.procs.append(proc)
        return proc

    def kill_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


@pytest.fixture
def recorders(ros_env: dict[str, str]) -> Iterator[Recorders]:
    started = Recorders(ros_env)
    yield started
    started.kill_all()


def stop(proc: subprocess.Popen[str], sig: signal.Signals) -> float:
    """Send ``sig`` and return the seconds until the process exited."""
    started = time.monotonic()
    proc.send_signal(sig)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"recorder ignored {sig.name} for 30 s")
    return time.monotonic() - started


def flushed_counts(bag_dir: Path) -> dict[str, int]:
    """Messages per topic already in the (unfinished) bag's MCAP files."""
    counts: dict[str, int] = {}
    for path in bag_dir.glob("*.mcap") if bag_dir.is_dir() else ():
        try:
            scan = scan_mcap(path)
        except NotABagError:  # being created
            continue
        topics = {cid: ch.topic for cid, ch in scan.channels.items()}
        for message in scan.messages:
            counts[topics[message.channel_id]] = counts.get(topics[message.channel_id], 0) + 1
    return counts


def from_the_recorder(topic: str, msg: Any) -> bool:
    """A /diagnostics message the recorder published itself (it records its own)."""
    return topic == DIAGNOSTICS.name and [s.name for s in msg.status] == ["recorder"]


def _decoded_by_topic(bag_path: Path) -> list[dict[str, list[Any]]]:
    """The bag's messages per topic as decoded by mcap_ros2 and by rosbags."""
    via_mcap: dict[str, list[Any]] = {}
    with BagReader(bag_path) as bag:
        for item in bag.messages():
            via_mcap.setdefault(item.topic, []).append(item.message)
    via_rosbags: dict[str, list[Any]] = {}
    with RosbagsReader(bag_path) as reader:
        for connection, _, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
            via_rosbags.setdefault(connection.topic, []).append(msg)
    return [via_mcap, via_rosbags]


def test_records_every_type_and_finishes_on_sigint(
    tmp_path: Path, recorders: Recorders, publisher: Publisher
) -> None:
    bag_dir = tmp_path / "roundtrip"
    recorder = recorders.start(bag_dir, "-p", "controller:=unit_test")
    publisher.command("wait", "ready")
    sent = {t.name: (2000 if t.name == GOAL_POINT.name else 10) for t in ALL_TOPICS}
    for name, count in sent.items():
        publisher.command(f"publish {name} 0 {count}", "done")

    def complete() -> bool:
        counts = flushed_counts(bag_dir)
        # The recorder's own /diagnostics are recorded too: at least the sent ones.
        reliable_done = all(counts.get(n, 0) == sent[n] or (n == DIAGNOSTICS.name and
                                                             counts.get(n, 0) >= sent[n])
                            for n in RELIABLE)
        return reliable_done and all(counts.get(t.name, 0) >= 1 for t in ALL_TOPICS)

    wait_until(complete, 60.0, "every message to reach the bag",
               lambda: f"sent {sent}, flushed {flushed_counts(bag_dir)}")
    elapsed = stop(recorder, signal.SIGINT)
    print(f"SIGINT: recorder exited after {elapsed:.2f} s")
    assert recorder.returncode == 0
    assert elapsed < SHUTDOWN_LIMIT_S

    topics = {t.name: t for t in ALL_TOPICS}
    mcap_path = bag_dir / "roundtrip_0.mcap"
    for bag_path in (bag_dir, mcap_path):  # a bag directory and the bare .mcap file
        for decoded in _decoded_by_topic(bag_path):
            # /tf and /tf_static are the recorder's own: one /tf per odometry message (two
            # transforms) and per /joint_states (one per wheel joint, on base_link), both
            # decoded from the bundled TFMessage definition (mcap_ros2) and by rosbags.
            tf_static, tf = decoded.pop(TF_STATIC.name), decoded.pop(TF.name)
            assert len(tf_static) == 1 and len(tf_static[0].transforms) == 4
            odometry = len(decoded[OBSERVER_ODOM.name]) + len(decoded[GROUND_TRUTH.name])
            joints = [m for m in tf if m.transforms[0].header.frame_id == "base_link"]
            trees = [m for m in tf if m.transforms[0].header.frame_id != "base_link"]
            assert len(trees) == odometry and all(len(m.transforms) == 2 for m in trees)
            assert len(joints) == len(decoded[JOINT_STATES.name])
            assert all([t.child_frame_id for t in m.transforms] ==
                       [f"{w}_link" for w in WHEELS] for m in joints)
            assert set(decoded) == set(topics)  # every type read back
            for name, all_messages in decoded.items():
                messages = [m for m in all_messages if not from_the_recorder(name, m)]
                indices = [index_of(m) for m in messages]
                if name in RELIABLE:
                    assert indices == list(range(sent[name])), name
                else:  # best effort: whatever arrived, in order and intact
                    assert indices == sorted(set(indices)) and indices[-1] < sent[name], name
                for msg, index in zip(messages, indices, strict=True):
                    assert_same(msg, make_message(topics[name], index), name)

    meta = read_metadata(bag_dir)
    assert meta.custom_data == {"controller": "unit_test"}
    assert yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(mcap_path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    assert meta.message_count == summary.statistics.message_count
    for channel_id, channel in summary.channels.items():
        entry = meta.topic(channel.topic)
        assert entry is not None
        assert entry.message_count == summary.statistics.channel_message_counts[channel_id]
        assert channel.metadata["offered_qos_profiles"] == entry.offered_qos_profiles
        assert yaml.safe_load(entry.offered_qos_profiles)[0]["reliability"] == (
            profile_for(KNOWN[channel.topic].qos).reliability.name.lower())
    assert meta.topic(GOAL_POINT.name).message_count == 2000  # type: ignore[union-attr]


def test_split_by_size_keeps_every_message(
    tmp_path: Path, recorders: Recorders, publisher: Publisher
) -> None:
    """max_bag_size splits the bag into complete files, as ros2 bag record does; every
    message sent on a reliable topic is in exactly one of them, in order."""
    bag_dir = tmp_path / "split"
    max_size = 128 * 1024
    recorder = recorders.start(bag_dir, "-p", f"max_bag_size:={max_size}",
                               "-p", "chunk_size_bytes:=32768", "-p", "controller:=split")
    publisher.command("wait", "ready")
    sent = {t.name: (2000 if t.name == GOAL_POINT.name else 300) for t in ALL_TOPICS}
    for name, count in sent.items():
        publisher.command(f"publish {name} 0 {count}", "done")

    def complete() -> bool:
        counts = flushed_counts(bag_dir)
        return all(counts.get(n, 0) >= sent[n] for n in RELIABLE)

    wait_until(complete, 60.0, "every reliable message to reach the bag",
               lambda: f"sent {sent}, flushed {flushed_counts(bag_dir)}")
    assert stop(recorder, signal.SIGINT) < SHUTDOWN_LIMIT_S
    assert recorder.returncode == 0

    meta = read_metadata(bag_dir)
    names = [f"split_{k}.mcap" for k in range(len(meta.files))]
    assert meta.relative_file_paths == names
    assert sorted(p.name for p in bag_dir.glob("*.mcap")) == sorted(names)
    assert len(names) >= 3
    per_topic: dict[str, int] = {}
    sizes = []
    for k, info in enumerate(meta.files):
        path = bag_dir / info.path
        sizes.append(path.stat().st_size)
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == info.message_count > 0
        assert summary.statistics.message_start_time == info.starting_time_ns
        for channel_id, count in summary.statistics.channel_message_counts.items():
            topic = summary.channels[channel_id].topic
            per_topic[topic] = per_topic.get(topic, 0) + count
        if k < len(meta.files) - 1:  # split once the closed chunks reached the size
            chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            last = chunks[-1]
            assert last.chunk_start_offset < max_size <= (
                last.chunk_start_offset + last.chunk_length + last.message_index_length)
    assert sum(f.message_count for f in meta.files) == meta.message_count
    assert per_topic == {t.name: t.message_count for t in meta.topics}
    assert sum(per_topic.values()) == meta.message_count
    print(f"split: {len(names)} files of {min(sizes)}-{max(sizes)} bytes (max_bag_size "
          f"{max_size}), {meta.message_count} messages, per file "
          f"{[f.message_count for f in meta.files]}")
    assert meta.custom_data == {"controller": "split"}
    for decoded in _decoded_by_topic(bag_dir):
        for name in RELIABLE:
            indices = [index_of(m) for m in decoded[name] if not from_the_recorder(name, m)]
            assert indices == list(range(sent[name])), name
            assert per_topic[name] == len(decoded[name])


def test_sigterm_finishes_a_valid_bag(
    tmp_path: Path, recorders: Recorders, publisher: Publisher
) -> None:
    bag_dir = tmp_path / "sigterm"
    recorder = recorders.start(bag_dir, "-p", f"topics:=['{WHEEL_CMD.name}']")
    publisher.command(f"wait {WHEEL_CMD.name}", "ready")
    publisher.command(f"publish {WHEEL_CMD.name} 0 50", "done")
    wait_until(lambda: flushed_counts(bag_dir).get(WHEEL_CMD.name) == 50, 60.0, "50 messages")
    elapsed = stop(recorder, signal.SIGTERM)
    print(f"SIGTERM: recorder exited after {elapsed:.2f} s")
    assert recorder.returncode == 0
    assert elapsed < SHUTDOWN_LIMIT_S
    with RosbagsReader(bag_dir) as reader:
        assert reader.message_count == 50
        assert [c.topic for c in reader.connections] == [WHEEL_CMD.name]


def test_sigkill_then_recover_loses_at_most_the_last_chunk(
    tmp_path: Path, recorders: Recorders, publisher: Publisher
) -> None:
    bag_dir = tmp_path / "killed"
    recorder = recorders.start(bag_dir, "-p", "scenario:=crash")
    publisher.command("wait", "ready")
    publisher.command(f"publish {GOAL_POINT.name} 0 300", "done")
    wait_until(lambda: flushed_counts(bag_dir).get(GOAL_POINT.name) == 300, 60.0, "a flush")
    publisher.command(f"publish {GOAL_POINT.name} 300 200", "done")
    recorder.kill()
    recorder.wait()
    assert not (bag_dir / "metadata.yaml").exists()
    with pytest.raises(Exception, match="metadata"):
        RosbagsReader(bag_dir).open()

    result = subprocess.run(
        [sys.executable, "-m", "omni_humanoid_tools.harness.cli", "recover", str(bag_dir)],
        capture_output=True, text=True, timeout=60, check=False,
    )
    assert result.returncode == 0, result.stderr
    assert "recovered" in result.stdout
    with RosbagsReader(bag_dir) as reader:
        # The recorder also records its own /diagnostics: count the goals alone.
        goals = [c for c in reader.connections if c.topic == GOAL_POINT.name]
        indices = [index_of(TYPESTORE.deserialize_cdr(raw, c.msgtype))
                   for c, _, raw in reader.messages(connections=goals)]
        assert sum(c.msgcount for c in goals) == len(indices)
    lost = 500 - len(indices)
    print(f"SIGKILL: {len(indices)} of 500 messages recovered, {lost} lost")
    assert indices == list(range(len(indices)))  # a clean prefix, nothing corrupted
    assert 0 <= lost <= 200  # at most what came after the last flush
    assert read_metadata(bag_dir).custom_data == {"scenario": "crash"}


def test_sim_time_log_times_follow_clock(
    tmp_path: Path, recorders: Recorders, publisher: Publisher
) -> None:
    """With use_sim_time (the default) log times are /clock times, not the system clock."""
    bag_dir = tmp_path / "simtime"
    recorder = recorders.start(
        bag_dir, "-p", f"topics:=['{CLOCK.name}', '{GROUND_TRUTH.name}']", sim_time=True
    )
    publisher.command(f"wait {CLOCK.name} {GROUND_TRUTH.name}", "ready")
    ticks_ns = []
    for index in range(1, 21):  # sim time `index` s, then a pose stamped at that time
        publisher.command(f"publish {CLOCK.name} {index} 1", "done")
        publisher.command(f"publish {GROUND_TRUTH.name} {index} 1", "done")
        ticks_ns.append(index * 10**9 + 1000 * index + 7)
    wait_until(lambda: flushed_counts(bag_dir).get(GROUND_TRUTH.name) == 20, 60.0, "20 poses")
    stop(recorder, signal.SIGINT)
    with BagReader(bag_dir) as bag:
        log_times = [item.log_time_ns for item in bag.messages([GROUND_TRUTH.name])]
        stamps = [index_of(item.message) for item in bag.messages([GROUND_TRUTH.name])]
    assert stamps == list(range(1, 21))
    # Each pose is logged at a /clock value, never at system time, in order. Which tick
    # depends on when the executor runs the pose's callback relative to the clock's: under
    # load it can be a few ticks either side of the pose's own stamp.
    assert all(t in ticks_ns for t in log_times), (log_times, ticks_ns)
    assert log_times == sorted(log_times)
    lag = [ticks_ns.index(t) - k for k, t in enumerate(log_times)]
    print(f"sim time: log time lag behind the stamp, in clock ticks: {lag}")


def test_existing_output_is_refused(tmp_path: Path, recorders: Recorders) -> None:
    bag_dir = tmp_path / "exists"
    bag_dir.mkdir()
    (bag_dir / "keep.txt").write_text("precious")
    recorder = recorders.start(bag_dir)
    assert recorder.wait(timeout=60) == 2
    log = Path(f"{bag_dir}.log").read_text()
    assert "already exists" in log and "Traceback" not in log
    assert [p.name for p in bag_dir.iterdir()] == ["keep.txt"]
