"""The log time of each recorded message, as ``ros2 bag record`` gives it (pure Python).

With sim time (``use_sim_time``, what ``ros2 bag record --use-sim-time`` records) a
message's log time is the newest /clock received before it; a /clock message itself gets
the clock as it was just before it. Messages received before the first /clock wait, and
get the log time of the first message received after it (0 if none comes). Without sim
time the log time is the receive time on the system clock.
"""

from __future__ import annotations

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
