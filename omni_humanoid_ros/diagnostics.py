"""/diagnostics, reported one way by every node (diagnostic_msgs/DiagnosticArray).

Each node publishes one status named after itself with a :class:`DiagnosticsReporter`,
every period of wall time whatever its inputs do (``LeanNode.every`` runs on the steady
clock). The values are strings, as diagnostic_msgs requires, with their units in the key
(``achieved_rate_hz``). The level is :class:`NodeHealth`'s rule: ERROR for the node's own
fault or a silent input, WARN for rejections counted since the previous report or the
node's own warning, else OK; the node adds its values, fault, warning and message as a
:class:`Report`.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Protocol

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock
from rclpy.publisher import Publisher

from omni_humanoid_ros.conversions import ns_to_stamp
from omni_humanoid_ros.topics import DIAGNOSTICS, Topic

HARDWARE_ID = "omni_humanoid"
#: The key of a count, from its source and reason (the loops' ``/observer/odom malformed``).
COUNT_KEY = "{source} {reason}"
#: The start of a WARN message listing the counts that rose.
COUNTED = "rejected since the last report: "


class Level(IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


def number(value: float, fmt: str = ".3f") -> str:
    """A diagnostic value of a float: ``nan`` stays ``nan``."""
    return "nan" if value != value else f"{value:{fmt}}"


@dataclass(frozen=True)
class Report:
    """A node's own part of one status.

    Attributes:
        values: its key/values (strings, the unit in the key).
        fault: if not empty, level ERROR with this message.
        warning: if not empty, level WARN with this message (unless ERROR or counts rose).
        message: the message when the level is OK.
    """

    values: Mapping[str, str] = field(default_factory=dict)
    fault: str = ""
    warning: str = ""
    message: str = "ok"


@dataclass(frozen=True)
class Silence:
    """An input whose silence is an error: ``no <name> for 2.0 s (wall)``; the seconds
    since its last message are the value ``key``."""

    name: str
    key: str

    @classmethod
    def of_topic(cls, topic: str) -> Silence:
        """A topic, its seconds under ``<topic> silent_s``."""
        return cls(topic, f"{topic} silent_s")


class NodeHealth:
    """The level, message and values of a node's status, pure Python (wall times passed in).

    An input is *silent* after ``silent_after_s`` of wall time without a message; counts
    (rejected messages, by source and reason) are compared with the previous status.

    Args:
        inputs: the inputs whose silence is watched.
        now_s: the wall time (s) the silence of every input is counted from.
        silent_after_s: the wall time without a message after which an input is silent
            (s).
        count_key: the value key of a count, from ``{source}`` and ``{reason}``.
        counted: the start of the WARN message listing the counts that rose.

    Example:
        >>> health = NodeHealth([Silence.of_topic("/sim/joint_states")], now_s=0.0)
        >>> health.received("/sim/joint_states", now_s=0.5)
        >>> health.count("/sim/joint_states", "non_finite")
        >>> level, message, values = health.status(Report(), now_s=1.0)
        >>> level.name, message, values["/sim/joint_states non_finite"]
        ('WARN', 'rejected since the last report: 1 /sim/joint_states non_finite', '1')
        >>> health.status(Report(), now_s=3.0)[:2]
        (<Level.ERROR: 2>, 'no /sim/joint_states for 2.5 s (wall)')
    """

    def __init__(self, inputs: Iterable[Silence] = (), *, now_s: float,
                 silent_after_s: float = 1.0, count_key: str = COUNT_KEY,
                 counted: str = COUNTED) -> None:
        self._inputs = {silence.name: silence for silence in inputs}
        self._last_s = dict.fromkeys(self._inputs, now_s)
        self.silent_after_s = silent_after_s
        self._count_key, self._counted = count_key, counted
        #: Every count so far, by (source, reason).
        self.counts: Counter[tuple[str, str]] = Counter()
        self._reported: Counter[tuple[str, str]] = Counter()

    def received(self, name: str, *, now_s: float) -> None:
        """A message of input ``name`` arrived at wall time ``now_s`` (s).

        Raises:
            KeyError: ``name`` is not a watched input.
        """
        if name not in self._last_s:
            raise KeyError(f"unknown input {name!r}")
        self._last_s[name] = now_s

    def count(self, source: str, reason: str) -> None:
        """One more message of ``source`` rejected for ``reason``."""
        self.counts[source, reason] += 1

    def status(self, report: Report, *, now_s: float, expected: Iterable[str] | None = None
               ) -> tuple[Level, str, dict[str, str]]:
        """The level, message and values at wall time ``now_s`` (s), with the node's
        ``report``; ``expected`` (default: all) are the inputs whose silence is an error
        now. The counts that rose are then taken as reported."""
        wanted = set(self._last_s if expected is None else expected)
        unheard = {n: now_s - t for n, t in self._last_s.items()}
        values = dict(report.values)
        values.update({self._inputs[n].key: f"{s:.1f}" for n, s in unheard.items()})
        values.update({self._count_key.format(source=source, reason=reason): str(n)
                       for (source, reason), n in sorted(self.counts.items())})
        new = self.counts - self._reported
        self._reported = self.counts.copy()
        silent = [f"no {n} for {s:.1f} s (wall)" for n, s in unheard.items()
                  if n in wanted and s > self.silent_after_s]
        if report.fault or silent:
            return Level.ERROR, report.fault or "; ".join(silent), values
        if new:
            return Level.WARN, self._counted + ", ".join(
                f"{n} {source} {reason}" for (source, reason), n in sorted(new.items())), values
        if report.warning:
            return Level.WARN, report.warning, values
        return Level.OK, report.message, values


class ReportingNode(Protocol):
    """What a :class:`DiagnosticsReporter` needs of its node (``runtime.LeanNode``)."""

    def get_name(self) -> str: ...

    def get_clock(self) -> Clock: ...

    def publisher(self, topic: Topic) -> Publisher: ...

    def every(self, period_s: float, callback: Callable[[], None]) -> None: ...


class DiagnosticsReporter:
    """A node's /diagnostics: one status named after it, every ``period_s`` of wall time
    and whenever :meth:`publish` is called.

    Args:
        node: the node; its name is the status name.
        report: the node's own part of each status.
        inputs: the inputs whose silence is an error.
        expected: the inputs whose silence is an error now (default: all).
        stamp_ns: the stamp of each status (ns), e.g. the newest input's sim time;
            default: the node's clock.
        period_s: wall time between two statuses (s).
        hardware_id: the status's hardware_id.
        count_key: the value key of a count (:class:`NodeHealth`).
        counted: the start of the WARN message listing the counts that rose.
    """

    def __init__(self, node: ReportingNode, report: Callable[[], Report], *,
                 inputs: Iterable[Silence] = (),
                 expected: Callable[[], Iterable[str]] | None = None,
                 stamp_ns: Callable[[], int] | None = None, period_s: float = 1.0,
                 hardware_id: str = HARDWARE_ID, count_key: str = COUNT_KEY,
                 counted: str = COUNTED) -> None:
        self._node = node
        self.health = NodeHealth(inputs, now_s=time.monotonic(), count_key=count_key,
                                 counted=counted)
        self._report, self._expected = report, expected
        self._stamp_ns = stamp_ns or (lambda: node.get_clock().now().nanoseconds)
        self._hardware_id = hardware_id
        self._pub = node.publisher(DIAGNOSTICS)
        node.every(period_s, self.publish)

    @property
    def counts(self) -> Counter[tuple[str, str]]:
        """Every count so far, by (source, reason)."""
        return self.health.counts

    def received(self, name: str) -> None:
        """A message of input ``name`` arrived now."""
        self.health.received(name, now_s=time.monotonic())

    def count(self, source: str, reason: str) -> None:
        """One more message of ``source`` rejected for ``reason``."""
        self.health.count(source, reason)

    def message(self) -> DiagnosticArray:
        """The status now, as a message (the counts that rose are taken as reported)."""
        expected = None if self._expected is None else self._expected()
        level, message, values = self.health.status(self._report(), now_s=time.monotonic(),
                                                    expected=expected)
        status = DiagnosticStatus(
            name=self._node.get_name(), hardware_id=self._hardware_id,
            level=bytes([int(level)]), message=message,
            values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = ns_to_stamp(self._stamp_ns())
        return msg

    def publish(self) -> None:
        """Publish the status now."""
        self._pub.publish(self.message())
