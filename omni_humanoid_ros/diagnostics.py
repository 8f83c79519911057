"""/diagnostics messages, built one way for every node (diagnostic_msgs/DiagnosticArray).

Each node publishes one status named after itself; the values are strings, as
diagnostic_msgs requires, with their units in the key (``achieved_rate_hz``).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from enum import IntEnum

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from omni_humanoid_ros.conversions import ns_to_stamp
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_ros.topics import DIAGNOSTICS

HARDWARE_ID = "omni_humanoid"


class Level(IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


def diagnostic_array(name: str, level: Level, message: str, values: Mapping[str, str],
                     stamp: Time, *, hardware_id: str = HARDWARE_ID) -> DiagnosticArray:
    """A DiagnosticArray holding one status of ``name`` with ``values`` as key/value pairs."""
    status = DiagnosticStatus(
        name=name, hardware_id=hardware_id, level=bytes([int(level)]), message=message,
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


def number(value: float, fmt: str = ".3f") -> str:
    """A diagnostic value of a float: ``nan`` stays ``nan``."""
    return "nan" if value != value else f"{value:{fmt}}"


class InputHealth:
    """What a node's /diagnostics say about its inputs: silence and rejections.

    Each input is *silent* after ``silent_after_s`` of wall time without a message (an
    input the node does not expect now, e.g. joint states while no arm moves, is left
    out by :meth:`report`'s ``expected``). Rejected messages are counted per input and
    reason; the level is ERROR while an expected input is silent, WARN when messages
    were rejected since the previous report, else OK.

    Example:
        >>> health = InputHealth(["/sim/joint_states"], silent_after_s=1.0, now_s=0.0)
        >>> health.received("/sim/joint_states", now_s=0.5)
        >>> health.rejected("/sim/joint_states", "non_finite")
        >>> level, message, values = health.report(now_s=1.0)
        >>> level.name, message, values["/sim/joint_states non_finite"]
        ('WARN', 'rejected since the last report: 1 /sim/joint_states non_finite', '1')
        >>> health.report(now_s=3.0)[:2]
        (<Level.ERROR: 2>, 'no /sim/joint_states for 2.5 s (wall)')
    """

    def __init__(self, names: list[str], *, silent_after_s: float = 1.0,
                 now_s: float) -> None:
        self._last = dict.fromkeys(names, now_s)
        self.silent_after_s = silent_after_s
        self._rejected: Counter[tuple[str, str]] = Counter()
        self._reported: Counter[tuple[str, str]] = Counter()

    def received(self, name: str, *, now_s: float) -> None:
        """A message of input ``name`` arrived."""
        self._last[name] = now_s

    def rejected(self, name: str, reason: str) -> None:
        """A message of input ``name`` was rejected for ``reason``."""
        self._rejected[name, reason] += 1

    def report(self, *, now_s: float, expected: Iterable[str] | None = None
               ) -> tuple[Level, str, dict[str, str]]:
        """Level, message and values of the inputs now; ``expected`` (default: all) are
        the inputs whose silence is a fault."""
        wanted = set(self._last if expected is None else expected)
        silent = {n: now_s - t for n, t in self._last.items()
                  if n in wanted and now_s - t > self.silent_after_s}
        values = {f"{n} silent_s": f"{now_s - t:.1f}" for n, t in self._last.items()}
        values.update({f"{n} {reason}": str(count)
                       for (n, reason), count in sorted(self._rejected.items())})
        new = self._rejected - self._reported
        self._reported = self._rejected.copy()
        if silent:
            return Level.ERROR, "; ".join(f"no {n} for {s:.1f} s (wall)"
                                          for n, s in silent.items()), values
        if new:
            return Level.WARN, "rejected since the last report: " + ", ".join(
                f"{count} {n} {reason}" for (n, reason), count in sorted(new.items())), values
        return Level.OK, "ok", values


class HealthReporter:
    """A node's /diagnostics about its inputs (:class:`InputHealth`), once per second of
    wall time, whatever the inputs do.

    Args:
        node: the node; its name is the status name.
        inputs: the input topic names.
        stamp_ns: the stamp of each report (ns), e.g. the newest input's sim time.
        values: more values for each report.
        expected: the inputs whose silence is a fault now (default: all).
    """

    def __init__(self, node: LeanNode, inputs: list[str], stamp_ns: Callable[[], int],
                 values: Callable[[], dict[str, str]] = dict,
                 expected: Callable[[], Iterable[str]] | None = None) -> None:
        self._node = node
        self.health = InputHealth(inputs, now_s=time.monotonic())
        self._stamp_ns, self._values, self._expected = stamp_ns, values, expected
        self._pub = node.publisher(DIAGNOSTICS)
        node.every(1.0, self.publish)

    def received(self, name: str) -> None:
        """A message of input ``name`` arrived."""
        self.health.received(name, now_s=time.monotonic())

    def rejected(self, name: str, reason: str) -> None:
        """A message of input ``name`` was rejected for ``reason``."""
        self.health.rejected(name, reason)

    def publish(self) -> None:
        """Publish the report now."""
        expected = None if self._expected is None else self._expected()
        level, message, values = self.health.report(now_s=time.monotonic(), expected=expected)
        values.update(self._values())
        stamp = ns_to_stamp(self._stamp_ns())
        self._pub.publish(diagnostic_array(self._node.get_name(), level, message, values, stamp))
