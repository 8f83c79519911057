"""How far the recorder has taken the run, and how far the plant may then step (pure Python).

In lockstep with ``lockstep_wait_for_recorder`` (docs/lockstep.md#nothing-lost) the
recorder publishes its *progress* ``P`` on /recorder/progress: it has taken every message
stamped before ``P`` on every counted stream. The plant does not step past ``P + W``
(``lockstep_recorder_window_s``), so no stream has more than ``W f + 1`` messages (``f``
its rate) that the recorder has not taken; with ``W f + 1`` below the writers' history
depth (:data:`LOCKSTEP_HISTORY_DEPTH`) no writer drops one the recorder has not received.

The counted streams are the recorded *tick streams*: those that, by the lockstep contract,
publish at every tick of their producer's rate from stamp 0 while their producer runs
(``omni_humanoid_ros.topics.TICK_STREAMS``). Each counts once its subscription has a
matched publisher or has taken a message, so a stream nobody publishes (the cascade's in
a PID run) holds nothing back. A stream's next message is stamped at least one period
after its last (the smallest positive gap between two of its stamps): until then it is
taken through that stamp. Before two messages, only through its last; before any, through
nothing (stamps start at 0).
"""

from __future__ import annotations

import math

#: The history depth of the lockstep streams' writers and readers (``qos.LOCKSTEP_QOS``).
LOCKSTEP_HISTORY_DEPTH = 100


class RecordingProgress:
    """The recorder's progress over its counted streams (module docstring).

    Args:
        streams: the names of the counted streams.

    Example:
        >>> p = RecordingProgress(["/clock", "/imu"])
        >>> p.matched({"/clock": 1, "/imu": 0}); p.progress_ns()  # /imu has no publisher
        0
        >>> for stamp in (0, 20): p.take("/clock", stamp)
        >>> p.progress_ns()  # the next /clock is stamped 40 or later
        40
        >>> p.matched({"/clock": 1, "/imu": 1}); p.progress_ns()  # /imu: nothing taken yet
        0
        >>> p.take("/imu", 0); p.progress_ns(), p.take("/imu", 4), p.progress_ns()
        (1, None, 8)
        >>> p.take("/other", 1000); p.progress_ns()  # not counted
        8
    """

    def __init__(self, streams: list[str] | tuple[str, ...]) -> None:
        self._streams = frozenset(streams)
        self._last: dict[str, int] = {}
        self._period: dict[str, int] = {}
        self._matched: set[str] = set()

    def take(self, stream: str, stamp_ns: int) -> None:
        """A message of ``stream`` stamped ``stamp_ns`` (ns) was taken."""
        if stream not in self._streams:
            return
        last = self._last.get(stream)
        if last is not None and stamp_ns > last:
            gap = stamp_ns - last
            self._period[stream] = min(gap, self._period.get(stream, gap))
        self._last[stream] = stamp_ns

    def matched(self, publishers: dict[str, int]) -> None:
        """The matched publishers per stream, as the subscriptions count them now."""
        self._matched = {s for s, n in publishers.items() if n > 0 and s in self._streams}

    def progress_ns(self) -> int | None:
        """Every counted stream's messages stamped before this (ns) have been taken; None
        when no stream counts."""
        counted = self._matched | self._last.keys()
        if not counted:
            return None
        return min(self._through(s) for s in counted)

    def _through(self, stream: str) -> int:
        last = self._last.get(stream)
        if last is None:
            return 0
        return last + self._period.get(stream, 1)


def max_window_s(rate_hz: float, depth: int = LOCKSTEP_HISTORY_DEPTH) -> float:
    """The longest window (s) that leaves a stream at ``rate_hz`` at most ``depth`` messages
    not taken: ``W f + 1 <= depth``.

    Example:
        >>> round(max_window_s(250.0), 3)  # 98 periods of 4 ms, and one more message
        0.396
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be positive and finite, got {rate_hz}")
    return (depth - 1) / rate_hz
