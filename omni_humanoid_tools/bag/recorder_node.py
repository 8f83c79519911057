"""The ``recorder`` node: records topics of the topic table into a rosbag2 MCAP bag.

Each topic gets a serialized (``raw=True``) subscription, so messages are stored as the CDR
bytes received, cut to their exact CDR length (see :mod:`omni_humanoid_tools.bag.cdr_length`).
Callbacks only stamp the message and put it on a queue; a writer thread owns the
:class:`~omni_humanoid_tools.bag.writer.BagWriter`, closes a chunk every ``flush_period_s``
(so a SIGKILL loses at most that much), and on SIGINT/SIGTERM finishes the bag (summary,
footer, metadata.yaml).

Times:
    * log time = the node clock when the callback runs (ns). With ``use_sim_time`` true (the
      default) that is /clock time, so log times line up with the header stamps of a
      simulated run; this is what ``ros2 bag record --use-sim-time`` does. Messages that
      arrive before the first /clock message (the clock still reads 0) get the log time of
      the first message received after it; /clock messages themselves are stamped with the
      clock as it was just before them.
    * publish time = the DDS source timestamp of the message (the publisher's system clock,
      ns), as rosbag2 Jazzy records it; the log time when the middleware gives none.

QoS: the subscription uses each topic kind's reliability and durability
(:func:`omni_humanoid_ros.qos.profile_for`), with history ``KEEP_ALL`` for reliable
topics and ``KEEP_LAST(queue_depth)`` for best-effort ones, so a busy executor loses nothing it
could have received. The offered profile recorded in the bag is the kind's profile, which
every publisher of the package uses.
"""

from __future__ import annotations

import importlib
import queue
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import NodeConfig, ParameterError, param
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.topics import ALL_TOPICS, Topic
from omni_humanoid_tools.bag.metadata import QosSpec, qos_profiles_yaml
from omni_humanoid_tools.bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagWriter
from omni_humanoid_tools.errors import BagError, BagInputError


@dataclass(frozen=True, kw_only=True)
class RecorderConfig(NodeConfig):
    """The recorder's parameters (DESIGN.md: ``output`` and ``topics``, plus bag options)."""

    output: str = param(
        "", "Bag directory to create (required); an existing one is refused", in_file=False)
    topics: tuple[str, ...] = param(
        tuple(t.name for t in ALL_TOPICS),
        "Topics to record, each a name from the package's topic table (default: all)")
    chunk_size_bytes: int = param(
        DEFAULT_CHUNK_SIZE, "MCAP chunk size in bytes before a chunk is closed",
        4096, 64 * 1024 * 1024)
    flush_period_s: float = param(
        1.0, "Close the open chunk and flush to the OS this often (s): the most a SIGKILL "
        "loses", 0.05, 60.0)
    compression: str = param("none", "MCAP chunk compression: none, lz4 or zstd")
    queue_depth: int = param(
        1000, "Subscription history depth of best-effort topics (messages)", 1, 1_000_000)
    custom_data: str = param(
        "", "Free metadata as comma-separated key=value pairs, e.g. 'operator=ana,seed=0'",
        in_file=False)
    controller: str = param(
        "", "Controller of the run (cascade or pid), kept in custom_data", in_file=False)
    scenario: str = param("", "Scenario name of the run, kept in custom_data", in_file=False)

    def __post_init__(self) -> None:
        if not self.output:
            raise ParameterError("parameter 'output' (the bag directory to create) is required")
        if self.compression not in COMPRESSIONS:
            raise ParameterError(
                f"parameter 'compression' must be one of {sorted(COMPRESSIONS)}, "
                f"got {self.compression!r}")
        select_topics(list(self.topics))
        parse_custom_data(self.custom_data)

    @property
    def all_custom_data(self) -> dict[str, str]:
        """``custom_data`` with the controller and scenario added."""
        data = parse_custom_data(self.custom_data)
        for key, value in (("controller", self.controller), ("scenario", self.scenario)):
            if value:
                data[key] = value
        return data


#: The writer thread is asked to stop with this on the queue.
_STOP = object()
#: Messages a callback takes directly from its subscription after the one it was given.
DRAIN_MAX = 200
#: How long shutdown waits for the writer thread to drain the queue and close the bag (s).
CLOSE_TIMEOUT_S = 4.0


@dataclass(frozen=True)
class _Item:
    topic: str
    data: bytes
    log_time_ns: int  # 0: the node clock had not started (no /clock yet)
    publish_time_ns: int
    sequence: int


def message_class(type_name: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type``."""
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def qos_spec(profile: QoSProfile) -> QosSpec:
    """The rosbag2 description of an rclpy profile (``system_default`` liveliness: automatic)."""
    liveliness = profile.liveliness
    default_liveliness = liveliness == LivelinessPolicy.SYSTEM_DEFAULT
    return QosSpec(
        history=profile.history.name.lower(),
        depth=profile.depth,
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=profile.deadline.nanoseconds or None,
        lifespan_ns=profile.lifespan.nanoseconds or None,
        liveliness="automatic" if default_liveliness else liveliness.name.lower(),
        liveliness_lease_ns=profile.liveliness_lease_duration.nanoseconds or None,
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def subscription_qos(offered: QoSProfile, queue_depth: int) -> QoSProfile:
    """The recorder's subscription profile for a topic whose publishers offer ``offered``."""
    reliable = offered.reliability == ReliabilityPolicy.RELIABLE
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST,
        depth=max(queue_depth, offered.depth),
        reliability=offered.reliability,
        durability=offered.durability,
    )


def parse_custom_data(text: str) -> dict[str, str]:
    """``'a=1,b=x'`` as ``{'a': '1', 'b': 'x'}``.

    Raises:
        ParameterError: an entry without ``=`` or with an empty key.
    """
    result: dict[str, str] = {}
    for entry in (e.strip() for e in text.split(",")):
        if not entry:
            continue
        key, sep, value = entry.partition("=")
        if not sep or not key.strip():
            raise ParameterError(f"parameter 'custom_data': {entry!r} is not key=value")
        result[key.strip()] = value.strip()
    return result


def select_topics(names: Sequence[str]) -> list[Topic]:
    """The table entries of ``names``, in the given order.

    Raises:
        ParameterError: an unknown or repeated name, or an empty list.
    """
    table = {t.name: t for t in ALL_TOPICS}
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ParameterError(
            f"parameter 'topics': unknown {unknown}; known topics: {sorted(table)}"
        )
    if len(set(names)) != len(names) or not names:
        raise ParameterError("parameter 'topics' must list each topic once, and at least one")
    return [table[n] for n in names]


class RecorderNode(Node):
    """Records the configured topics into a new bag directory."""

    def __init__(self) -> None:
        super().__init__("recorder")
        config = RecorderConfig.declare(self)
        topics = select_topics(list(config.topics))
        self._flush_period_s = config.flush_period_s
        self._bag = BagWriter(
            Path(config.output),
            chunk_size=config.chunk_size_bytes,
            compression=config.compression,
            custom_data=config.all_custom_data,
        )
        try:
            self._bag.open()
        except BagInputError as exc:
            raise ParameterError(f"parameter 'output': {exc}") from None
        for topic in topics:
            offered = profile_for(topic.qos)
            self._bag.add_topic(topic.name, topic.type, qos_profiles_yaml([qos_spec(offered)]))
        self._queue: queue.SimpleQueue[_Item | object] = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._write_loop, name="bag_writer", daemon=True)
        self._thread.start()
        for topic in topics:
            self._subscribe(topic, subscription_qos(profile_for(topic.qos), config.queue_depth))
        self.get_logger().info(
            f"recording {len(topics)} topics to {self._bag.bag_dir} "
            f"(flush every {self._flush_period_s} s)"
        )

    def _subscribe(self, topic: Topic, qos: QoSProfile) -> None:
        """A raw subscription whose callback also drains what else is waiting on it.

        rclpy's executor rebuilds its wait set for every message it takes, which caps it at
        a few thousand messages per second; taking the backlog of a subscription directly in
        its callback (at most :data:`DRAIN_MAX` at a time, so other topics and /clock keep
        their turn) lets the recorder keep up with a full run.
        """
        clock = self.get_clock()
        put = self._queue.put
        name = topic.name
        subscription: list[Subscription] = []

        def enqueue(data: bytes, info: dict[str, Any]) -> None:
            put(_Item(name, data, clock.now().nanoseconds, info.get("source_timestamp") or 0,
                      info.get("publication_sequence_number") or 0))

        def callback(data: bytes, info: dict[str, Any]) -> None:
            enqueue(data, info)
            sub = subscription[0]
            for _ in range(DRAIN_MAX):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    return
                enqueue(*taken)

        # rclpy passes the MessageInfo to callbacks taking two arguments; its stubs only
        # declare the one-argument form.
        handler = cast("Callable[[bytes], None]", callback)
        subscription.append(
            self.create_subscription(message_class(topic.type), name, handler, qos, raw=True)
        )

    def _write_loop(self) -> None:
        pending: list[_Item] = []  # received while the clock still read 0
        next_flush = time.monotonic() + self._flush_period_s
        try:
            while True:
                timeout = max(0.0, next_flush - time.monotonic())
                try:
                    item = self._queue.get(timeout=timeout)
                except queue.Empty:
                    item = None
                if item is _STOP:
                    break
                if isinstance(item, _Item):
                    if item.log_time_ns == 0:
                        pending.append(item)
                    else:
                        for early in pending:
                            self._write(early, item.log_time_ns)
                        pending.clear()
                        self._write(item, item.log_time_ns)
                if time.monotonic() >= next_flush:
                    self._bag.flush()
                    next_flush = time.monotonic() + self._flush_period_s
            for early in pending:
                self._write(early, 0)
        except BaseException as exc:  # reported by close_bag
            self._error = exc
            self.get_logger().error(f"bag writer stopped: {exc!r}; nothing more is recorded")

    def _write(self, item: _Item, log_time_ns: int) -> None:
        self._bag.write(
            item.topic, item.data, log_time_ns, item.publish_time_ns or log_time_ns, item.sequence
        )

    def close_bag(self) -> None:
        """Stop recording: drain the queue, then finish the bag; idempotent.

        Raises:
            BagError: the writer thread failed or did not finish in time.
        """
        if self._closed:
            return
        self._closed = True
        for subscription in list(self.subscriptions):
            self.destroy_subscription(subscription)
        self._queue.put(_STOP)
        self._thread.join(CLOSE_TIMEOUT_S)
        if self._thread.is_alive():
            raise BagError(f"bag writer did not finish within {CLOSE_TIMEOUT_S} s")
        meta = self._bag.close()
        if self._error is not None:
            raise BagError(f"bag writer failed: {self._error!r}") from self._error
        trimmed = self._bag.file.trimmed_bytes
        report = f"wrote {meta.message_count} messages to {self._bag.bag_dir}" + (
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
    # SingleThreadedExecutor: under the events executor, test_recorder's every-type test
    # lost messages (checked with rclpy 7.1.6).
    return run_node(RecorderNode, args, events_executor=False)


if __name__ == "__main__":
    sys.exit(main())
