"""The ``recorder`` node: records topics of the topic table into a rosbag2 MCAP bag.

Each topic gets a serialized (``raw=True``) subscription, so messages are stored as the CDR
bytes received, cut to their exact CDR length (see :mod:`omni_humanoid_tools.bag.cdr_length`).
Nothing wakes the recorder but a wall-clock poll every ``poll_period_s``: it then takes
every message waiting on every subscription at once (about 40 us per message instead of
the 300-500 us of an executor callback), orders them by their receive time, and writes
them. Every ``flush_period_s`` it closes the open chunk (so a SIGKILL loses at most that
much); on SIGINT/SIGTERM it takes what is left and finishes the bag (summary, footer,
metadata.yaml). With ``max_bag_size`` or ``max_bag_duration`` the bag is split into
several storage files as ``ros2 bag record`` splits it
(:class:`omni_humanoid_tools.bag.writer.BagWriter`).

Times:
    * log time: with ``use_sim_time`` true (the default), the sim time at which the message
      was received, which is what ``ros2 bag record --use-sim-time`` records: the newest
      recorded /clock received before it (a /clock message itself gets the clock as it was
      just before it). Messages received before the first /clock get the log time of the
      first message received after it. With ``use_sim_time`` false, the receive time on the
      system clock, as ``ros2 bag record`` records it
      (:class:`omni_humanoid_tools.bag.log_times.LogClock`).
    * in lockstep (``lockstep``) the log times are those that receive order gives when
      nothing races, computed from the stamps (:class:`~omni_humanoid_tools.bag.log_times.
      StampedLog`): messages are held until /clock is ``lockstep_hold_s`` past their stamp
      and written in (log time, stamp, topic, sequence) order. With the run's end
      (``end_goals``, ``end_after_last_goal_s``, ``end_time_s``; :mod:`omni_humanoid_core.
      run_end`, learned from the /goal_reached it takes) nothing stamped after the end is
      written. Two lockstep runs of one scenario and seed then give the same messages
      (docs/lockstep.md#the-end).
    * in lockstep the recorder publishes, after each poll, its progress on
      /recorder/progress (rosgraph_msgs/Clock, not recorded): it has taken every message
      stamped before that time on every recorded tick stream
      (:class:`omni_humanoid_core.recording_progress.RecordingProgress`); a plant with
      ``lockstep_wait_for_recorder`` steps at most its window past it
      (docs/lockstep.md#nothing-lost).
    * publish time = the DDS source timestamp of the message (the publisher's system clock,
      ns), as rosbag2 Jazzy records it; the log time when the middleware gives none.

TF (``tf``, on by default, when /observer/odom, /sim/ground_truth or /joint_states is
recorded): /tf and /tf_static (``tf2_msgs/msg/TFMessage``, whose package the pip-only
install lacks, so nothing is subscribed) are built from each recorded /observer/odom (the
estimate tree), /sim/ground_truth (the truth tree) and /joint_states (every moving joint
of the URDF, the role of robot_state_publisher) by :mod:`omni_humanoid_ros.tf`, the code
path a full ROS install publishes on DDS, and written with the same log and publish times;
/tf_static (``world -> odom`` and the URDF's fixed frames) once, before the first
message, stamped with its log time.

QoS (:mod:`omni_humanoid_tools.bag.recorder_qos`): the subscription uses each topic kind's
reliability and durability (:func:`omni_humanoid_ros.qos.profile_for`, lockstep-aware),
with history ``KEEP_ALL`` for reliable topics and ``KEEP_LAST(queue_depth)`` for
best-effort ones, so nothing the poll could have taken is lost. The offered profile
recorded in the bag is the kind's profile, which every publisher of the package uses.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

from omni_humanoid_core import frames
from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_core.param_schema import ParameterError
from omni_humanoid_core.recording_progress import RecordingProgress
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_ros import tf
from omni_humanoid_ros.cdr import encode_clock, header_stamp_ns
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_ros.topics import (
    CLOCK,
    GOAL_REACHED,
    GROUND_TRUTH,
    JOINT_STATES,
    OBSERVER_ODOM,
    RECORDER_PROGRESS,
    TF,
    TF_STATIC,
    TICK_STREAMS,
    Topic,
    message_class,
)
from omni_humanoid_sim.robot_model import build_urdf
from omni_humanoid_tools.bag.log_times import LogClock, StampedLog
from omni_humanoid_tools.bag.metadata import qos_profiles_yaml
from omni_humanoid_tools.bag.recorder_qos import qos_spec, subscription_qos
from omni_humanoid_tools.bag.writer import BagWriter
from omni_humanoid_tools.config import RecorderConfig, select_topics
from omni_humanoid_tools.errors import BagError, BagInputError

#: Key prefix of the recorder's /diagnostics values that count matched publishers per topic.
PUBLISHERS_KEY = "publishers "
#: The /diagnostics value counting the /goal_reached messages taken (written, or held to be
#: written in lockstep): the harness stops a run only once the recorder has every one it
#: saw (a run under load had lost the last one).
GOALS_REACHED_KEY = "goal_reached taken"
#: Message types without a header stamp (their lockstep order is their arrival).
UNSTAMPED_TYPES = frozenset({"std_msgs/msg/String", "geometry_msgs/msg/Twist",
                             "tf2_msgs/msg/TFMessage"})
#: The recorded topics /tf is built from (:mod:`omni_humanoid_ros.tf`).
TF_SOURCES: tuple[Topic, ...] = (OBSERVER_ODOM, GROUND_TRUTH, JOINT_STATES)
#: Wall time between two checks of the subscriptions' matched publishers (s).
MATCH_CHECK_PERIOD_S = 0.2


class RecorderNode(LeanNode):
    """Records the configured topics into a new bag directory."""

    def __init__(self) -> None:
        super().__init__("recorder")
        config = declare_config(RecorderConfig, self)
        self.lockstep = config.lockstep
        topics = select_topics(list(config.topics))
        self._bag = BagWriter(
            Path(config.output),
            chunk_size=config.chunk_size_bytes,
            compression=config.compression,
            custom_data=config.all_custom_data,
            max_bag_size=config.max_bag_size,
            max_bag_duration_s=config.max_bag_duration,
        )
        try:
            self._bag.open()
        except BagInputError as exc:
            raise ParameterError(f"parameter 'output': {exc}") from None
        self._log_clock = LogClock[tuple[str, bytes, dict[str, Any]]](
            sim_time=bool(self.get_parameter("use_sim_time").value))
        self._batch: list[tuple[int, str, bytes, dict[str, Any]]] = []
        self._stamped = StampedLog[tuple[str, bytes, dict[str, Any], int | None]](
            round(config.lockstep_hold_s * 1e9))
        self._run_end = config.run_end() if config.lockstep else None
        self._unstamped = {t.name for t in topics if t.type in UNSTAMPED_TYPES}
        #: Messages not written because they were stamped after the run's end.
        self.after_end = 0
        self._closed = False
        self._recorded_subs: dict[str, Subscription] = {}
        # Lockstep: how far every recorded tick stream is taken, published after each poll.
        self._progress = RecordingProgress([t.name for t in topics if t in TICK_STREAMS])
        self._progress_pub = self.publisher(RECORDER_PROGRESS) if self.lockstep else None
        self._progress_sent: int | None = None
        for topic in topics:
            offered = profile_for(topic.qos, lockstep=config.lockstep)
            self._bag.add_topic(topic.name, topic.type, qos_profiles_yaml([qos_spec(offered)]))
            self._subscribe(topic, subscription_qos(offered, config.queue_depth))
        # TF only when it has a source: /observer/odom, /sim/ground_truth or /joint_states.
        with_tf = config.tf and any(t in TF_SOURCES for t in topics)
        self._tf_config = load_robot_config() if with_tf else None
        self._tf_static_written = False
        self.tf_errors = 0
        self._tf_builders: dict[str, Callable[[bytes], bytes]] = {}
        if self._tf_config is not None:
            height = frames.base_height_m(self._tf_config)
            joints = JointFrames.from_urdf(build_urdf(self._tf_config))
            self._tf_builders = {
                OBSERVER_ODOM.name: lambda data: tf.estimate_tf_bytes(data, height),
                GROUND_TRUTH.name: lambda data: tf.truth_tf_bytes(data, height),
                JOINT_STATES.name: lambda data: tf.joint_tf_bytes(data, joints)}
            for topic in (TF, TF_STATIC):
                offered = profile_for(topic.qos, lockstep=config.lockstep)
                self._bag.add_topic(topic.name, topic.type,
                                    qos_profiles_yaml([qos_spec(offered)]))
        self._matched: dict[str, int] = {}
        self._goals_reached_taken = 0
        self._goals_reached_taken_reported = 0
        self.every(config.poll_period_s, self._write_batch)
        self.every(config.flush_period_s, self._bag.flush)
        self.every(MATCH_CHECK_PERIOD_S, self._check_matches)
        self.diagnostics = DiagnosticsReporter(self, self._report)
        limits = [f"{config.max_bag_size} bytes"] if config.max_bag_size else []
        limits += [f"{config.max_bag_duration} s"] if config.max_bag_duration else []
        split = f", a new file at {' or '.join(limits)}" if limits else ""
        self.get_logger().info(
            f"recording {len(topics)} topics to {self._bag.bag_dir} "
            f"(poll every {config.poll_period_s} s, flush every {config.flush_period_s} s"
            f"{split})")

    def _subscribe(self, topic: Topic, qos: QoSProfile) -> None:
        batch, name = self._batch, topic.name

        def callback(data: bytes, info: dict[str, Any]) -> None:
            batch.append((info.get("received_timestamp") or 0, name, data, info))
            if name == GOAL_REACHED.name:
                self._goals_reached_taken += 1
                if self._run_end is not None:
                    # A malformed one is recorded as received; no end comes from it.
                    with contextlib.suppress(ValueError):
                        self._run_end.reached(header_stamp_ns(data))

        # rclpy passes the MessageInfo to callbacks taking two arguments; its stubs only
        # declare the one-argument form.
        handler = cast("Callable[[bytes], None]", callback)
        sub = self.create_subscription(message_class(topic.type), name, handler, qos, raw=True)
        self._recorded_subs[name] = sub
        self.poll(sub)

    def matched_publishers(self) -> dict[str, int]:
        """Per recorded topic, the publishers its subscription is matched with now."""
        return {name: sub.get_publisher_count() for name, sub in self._recorded_subs.items()}

    def _check_matches(self) -> None:
        """Report at once when a publisher is matched or lost (the harness waits for it)."""
        if self.matched_publishers() != self._matched:
            self.diagnostics.publish()

    def _report(self) -> Report:
        """The recorder's part of its /diagnostics: what it wrote, whom it hears."""
        self._matched = self.matched_publishers()
        values = {"messages_written": str(self._bag.message_count),
                  "tf_errors": str(self.tf_errors),
                  GOALS_REACHED_KEY: str(self._goals_reached_taken)}
        if self.lockstep:
            end = None if self._run_end is None else self._run_end.end_ns
            progress = self._progress_sent
            values.update({"held": str(self._stamped.held),
                           "progress_s": "" if progress is None else f"{progress / 1e9:.3f}",
                           "run_end_s": "" if end is None else f"{end / 1e9:.3f}",
                           "after_end_dropped": str(self.after_end)})
        values.update({f"{PUBLISHERS_KEY}{name}": str(n) for name, n in self._matched.items()})
        return Report(values, message=f"recording to {self._bag.bag_dir}")

    def _write_batch(self) -> None:
        """Write what the last wake took, in receive order, with its log times."""
        batch = sorted(self._batch, key=lambda item: item[0])
        self._batch.clear()
        reached_before = self._goals_reached_taken_reported
        if self.lockstep:
            self._hold(batch)
            self._publish_progress()
            self._write_released(self._stamped.release())
        else:
            for received_ns, topic, data, info in batch:
                clock_ns = header_stamp_ns(data) if topic == CLOCK.name else None
                for item, log_time_ns in self._log_clock.log(received_ns, (topic, data, info),
                                                             clock_ns):
                    self._write(*item, log_time_ns)
        if self._goals_reached_taken != reached_before:
            self._goals_reached_taken_reported = self._goals_reached_taken
            self.diagnostics.publish()  # at once: the harness waits for it to stop the run

    def _hold(self, batch: list[tuple[int, str, bytes, dict[str, Any]]]) -> None:
        """Lockstep: hold what was taken, by stamp (:class:`StampedLog`)."""
        for _received_ns, topic, data, info in batch:
            try:
                stamp = None if topic in self._unstamped else header_stamp_ns(data)
            except ValueError:
                stamp = None
            self._stamped.add(stamp, (topic, data, info, stamp), topic,
                              info.get("publication_sequence_number") or 0,
                              clock=topic == CLOCK.name)
            if stamp is not None:
                self._progress.take(topic, stamp)

    def _publish_progress(self) -> None:
        """Lockstep: publish how far every recorded tick stream is taken, when it moved."""
        if self._progress_pub is None:
            return
        self._progress.matched(self.matched_publishers())
        progress = self._progress.progress_ns()
        if progress is not None and progress != self._progress_sent:
            self._progress_sent = progress
            self._progress_pub.publish(encode_clock(progress))

    def _write_released(
            self, released: list[tuple[tuple[str, bytes, dict[str, Any], int | None], int]]
    ) -> None:
        """Write what the stamped log released, but nothing stamped after the run's end."""
        for (topic, data, info, stamp), log_time_ns in released:
            if self._run_end is not None and stamp is not None and self._run_end.after(stamp):
                self.after_end += 1
                continue
            self._write(topic, data, info, log_time_ns)

    def _write(self, topic: str, data: bytes, info: dict[str, Any], log_time_ns: int) -> None:
        publish_ns = info.get("source_timestamp") or log_time_ns
        sequence = info.get("publication_sequence_number") or 0
        if self._tf_config is not None and not self._tf_static_written:
            self._tf_static_written = True
            self._bag.write(TF_STATIC.name, tf.static_tf_bytes(log_time_ns, self._tf_config),
                            log_time_ns, log_time_ns, 0)
        self._bag.write(topic, data, log_time_ns, publish_ns, sequence)
        build = self._tf_builders.get(topic)
        if build is not None:
            try:
                transforms = build(data)
            except ValueError as exc:
                self.tf_errors += 1
                self.get_logger().warning(f"{topic}: no /tf for this message: {exc}",
                                          throttle_duration_sec=5.0)
                return
            self._bag.write(TF.name, transforms, log_time_ns, publish_ns, sequence)

    def close_bag(self) -> None:
        """Stop recording: take what is waiting, write it, then finish the bag; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._write_batch()
        self._write_released(self._stamped.release(everything=True))
        for item, log_time_ns in self._log_clock.rest():
            self._write(*item, log_time_ns)
        meta = self._bag.close()
        trimmed = self._bag.trimmed_bytes
        files = len(meta.files)
        report = f"wrote {meta.message_count} messages to {self._bag.bag_dir}" + (
            f" in {files} files" if files > 1 else "") + (
            f" ({trimmed} padding bytes removed)" if trimmed else ""
        )
        if self.context.ok():
            self.get_logger().info(report)
        else:  # after SIGINT/SIGTERM the context is shut down and /rosout is gone
            print(f"[recorder] {report}", file=sys.stderr)

    def destroy_node(self) -> None:
        """Finish the bag, then destroy the node."""
        try:
            self.close_bag()
        except BagError as exc:
            print(f"error: {exc}", file=sys.stderr)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the recorder; returns the exit code (2 for a bad parameter or existing bag)."""
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
