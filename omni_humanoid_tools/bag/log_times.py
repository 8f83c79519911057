"""The log time of each recorded message, as ``ros2 bag record`` gives it (pure Python).

With sim time (``use_sim_time``, what ``ros2 bag record --use-sim-time`` records) a
message's log time is the newest /clock received before it; a /clock message itself gets
the clock as it was just before it. Messages received before the first /clock wait, and
get the log time of the first message received after it (0 if none comes). Without sim
time the log time is the receive time on the system clock.
"""

from __future__ import annotations

import bisect
import heapq
from typing import Generic, TypeVar

T = TypeVar("T")


class LogClock(Generic[T]):
    """Log times for messages taken in receive order; each message is any item ``T``.

    Args:
        sim_time: log in sim time (/clock) rather than the system clock.

    Example:
        >>> clock = LogClock[str](sim_time=True)
        >>> clock.log(5, "early pose"), clock.log(6, "/clock", clock_ns=2_000)
        ([], [])
        >>> clock.log(7, "pose")
        [('early pose', 2000), ('/clock', 2000), ('pose', 2000)]
        >>> clock.log(8, "/clock", clock_ns=4_000), clock.log(9, "pose")
        ([('/clock', 2000)], [('pose', 4000)])
    """

    def __init__(self, *, sim_time: bool) -> None:
        self.sim_time = sim_time
        self._clock_ns = 0
        self._pending: list[T] = []

    def log(self, received_ns: int, item: T, clock_ns: int | None = None
            ) -> list[tuple[T, int]]:
        """The items to write now, in order, with their log times (ns), once ``item`` was
        received at ``received_ns`` (system clock, ns). ``clock_ns``: the time a /clock
        message carries (ns); None for any other message."""
        if not self.sim_time:
            return [(item, received_ns)]
        if self._clock_ns == 0:
            self._pending.append(item)
            ready = []
        else:
            ready = [(early, self._clock_ns) for early in self._pending]
            ready.append((item, self._clock_ns))
            self._pending.clear()
        if clock_ns is not None:
            self._clock_ns = clock_ns or self._clock_ns
        return ready

    def rest(self) -> list[tuple[T, int]]:
        """The items still waiting for a first /clock, at log time 0 (the bag closes)."""
        rest = [(item, 0) for item in self._pending]
        self._pending.clear()
        return rest


class StampedLog(Generic[T]):
    """Lockstep log times and order: a function of the stamps alone (docs/recording.md).

    In lockstep every message belongs to a tick, and the tick's /clock is published before
    anything stamped with it, so the log time that receive order would give is the newest
    /clock stamped at or before the message's own stamp; a /clock gets the one before it,
    and what precedes the first non-zero /clock (the start state, the route) gets that
    first one, as :class:`LogClock` gives them. Here those log times are computed from the
    stamps, not from the order in which messages arrived, and messages are held until
    /clock is ``hold_ns`` past their stamp, then released ordered by (log time, stamp,
    topic, sequence): two runs with the same messages write the same bag.

    Args:
        hold_ns: how far /clock must be past a message's stamp before it is released (ns).

    Example:
        >>> log = StampedLog[str](hold_ns=40)
        >>> for stamp, name in ((0, "/clock"), (0, "truth"), (None, "urdf"), (20, "/clock"),
        ...                     (24, "truth"), (20, "truth"), (40, "/clock")):
        ...     log.add(stamp, name, name, 0, clock=name == "/clock")
        >>> log.release()  # /clock is at 40: what is stamped at or before 0
        [('urdf', 20), ('/clock', 20), ('truth', 20)]
        >>> log.release(everything=True)
        [('/clock', 20), ('truth', 20), ('truth', 20), ('/clock', 20)]
    """

    def __init__(self, hold_ns: int) -> None:
        self.hold_ns = hold_ns
        self._clocks: list[int] = []  # the non-zero /clock stamps, ascending
        # A heap by stamp: a poll releases what is due without scanning what is not.
        self._held: list[tuple[int, int, str, int, T, bool]] = []
        self._count = 0

    def add(self, stamp_ns: int | None, item: T, topic: str, sequence: int, *,
            clock: bool = False) -> None:
        """Hold ``item`` of ``topic`` with its stamp (None: an unstamped message, ordered at
        the newest /clock received so far)."""
        if stamp_ns is None:
            stamp_ns = self._clocks[-1] if self._clocks else -1
        if clock and stamp_ns > 0:  # a /clock taken late still counts, in its place
            index = bisect.bisect_left(self._clocks, stamp_ns)
            if index == len(self._clocks) or self._clocks[index] != stamp_ns:
                self._clocks.insert(index, stamp_ns)
        self._count += 1
        heapq.heappush(self._held, (stamp_ns, self._count, topic, sequence, item, clock))

    def _log_time(self, stamp_ns: int, clock: bool) -> int:
        clocks = self._clocks
        if not clocks:
            return 0
        index = bisect.bisect_left(clocks, stamp_ns) if clock else bisect.bisect_right(
            clocks, stamp_ns)
        return clocks[index - 1] if index > 0 else clocks[0]

    def release(self, *, everything: bool = False) -> list[tuple[T, int]]:
        """The held items now due (all with ``everything``), in order, with log times."""
        if everything:
            due, self._held = self._held, []
        elif not self._clocks:
            return []
        else:
            limit = self._clocks[-1] - self.hold_ns
            due = []
            while self._held and self._held[0][0] <= limit:
                due.append(heapq.heappop(self._held))
        keyed = sorted((self._log_time(h[0], h[5]), h[0], h[2], h[3], i)
                       for i, h in enumerate(due))
        return [(due[k[4]][4], k[0]) for k in keyed]

    @property
    def held(self) -> int:
        """How many messages are held."""
        return len(self._held)
