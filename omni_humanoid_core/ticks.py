"""When a loop ticks, and with which inputs: stamps decide, never arrival order (pure).

A loop of rate ``f`` ticks at the sim times ``k / f`` (integer nanoseconds). Its time is the
newest stamp among its inputs, so the ticks follow the data (the plant's clock, carried by
every stamp) and need no timer. For tick ``t`` each input contributes its newest message
stamped at or before ``t`` (an input faster than the loop can be kept undecoded until a
tick uses it: :meth:`TickScheduler.defer`). An input is *complete* for ``t`` once the
message of its producer's last due tick, ``floor(t f_p) / f_p``, has arrived: producers
publish in stamp order, so nothing the tick should use can still come.

Two modes (:class:`TickScheduler`):

* ``lockstep``: tick ``t`` runs only when every input is complete for ``t`` (and the
  node's own condition holds, e.g. the position loop has a goal). Identical inputs give
  identical runs, whatever the machine's load.
* free-running: tick ``t`` runs when its inputs are complete, or ``grace_s`` of wall time
  after it became due, with the newest messages there are. A dead producer then costs a
  tick at most ``grace_s`` of delay, and its input goes stale by its stamps.

Ticks are never repeated and never skipped: after a stall every due tick runs, in order
(each with the inputs of its own time), unless the backlog exceeds ``max_backlog``; then
the oldest are dropped and counted as missed.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

NS_PER_S = 1_000_000_000


def period_ns(rate_hz: float) -> int:
    """The period of ``rate_hz`` in integer nanoseconds.

    Example:
        >>> period_ns(250.0), period_ns(10.0)
        (4000000, 100000000)
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f"rate_hz must be positive and finite, got {rate_hz}")
    return round(NS_PER_S / rate_hz)


def last_due_ns(t_ns: int, producer_period_ns: int) -> int:
    """The producer's last tick at or before ``t_ns`` (ns).

    Example:
        >>> last_due_ns(128_000_000, 20_000_000)  # a 50 Hz producer at t = 0.128 s
        120000000
    """
    return (t_ns // producer_period_ns) * producer_period_ns


class Deferred:
    """A message kept as it arrived, to be decoded only if a tick uses it."""

    __slots__ = ("data",)

    def __init__(self, data: Any) -> None:
        self.data = data


_REJECTED = object()  # a deferred message its decoder refused


@dataclass
class InputHistory:
    """The newest messages of one input, in stamp order (older ones are forgotten).

    With ``decode``, a message offered as :class:`Deferred` is decoded when :meth:`at`
    first reaches it: ``decode(data)`` gives its value, or None to refuse it. A refused
    message's value is passed over (a tick takes the message before it), but its stamp
    still counts: it completes the input, moves the loop's time and, as the first
    message, starts the schedule. An input faster than its loop then decodes only the
    messages ticks use (the position loop uses one odometry message in 25).
    """

    producer_period_ns: int
    depth: int = 32
    decode: Callable[[Any], Any] | None = None
    _items: deque[tuple[int, Any]] = field(default_factory=deque)

    @property
    def newest_ns(self) -> int | None:
        """The newest stamp received, ns; None before the first message."""
        return self._items[-1][0] if self._items else None

    @property
    def newest(self) -> tuple[int, Any] | None:
        """The newest usable message: (stamp ns, value), or None before the first (or if
        every message kept was refused)."""
        newest = self.newest_ns
        return None if newest is None else self.at(newest)

    def add(self, stamp_ns: int, value: Any) -> bool:
        """Keep a message; False (dropped) if its stamp is not after the newest one."""
        if self._items and stamp_ns <= self._items[-1][0]:
            return False
        self._items.append((stamp_ns, value))
        while len(self._items) > self.depth:
            self._items.popleft()
        return True

    def at(self, t_ns: int) -> tuple[int, Any] | None:
        """The newest usable message stamped at or before ``t_ns``: (stamp ns, value), or
        None. Deferred messages on the way are decoded (once), refused ones passed over."""
        items = self._items
        for index in range(len(items) - 1, -1, -1):
            stamp, value = items[index]
            if stamp > t_ns:
                continue
            if type(value) is Deferred:
                if self.decode is None:
                    raise TypeError("a Deferred message on an input without a decoder "
                                    "(TickScheduler.defer)")
                decoded = self.decode(value.data)
                value = _REJECTED if decoded is None else decoded
                items[index] = (stamp, value)
            if value is not _REJECTED:
                return stamp, value
        return None

    def complete_for(self, t_ns: int) -> bool:
        """True once the producer's message of its last due tick at ``t_ns`` has arrived."""
        newest = self.newest_ns
        return newest is not None and newest >= last_due_ns(t_ns, self.producer_period_ns)

    def clear(self) -> None:
        """Forget every message."""
        self._items.clear()


@dataclass(frozen=True)
class Tick:
    """One tick to run.

    Attributes:
        t_ns: the tick's sim time, ns.
        dt_s: time since the previous tick run, s (the period for the first).
        inputs: per input, (stamp ns, value) of its newest message at or before ``t_ns``,
            or None.
        complete: every input was complete for ``t_ns`` (always true in lockstep).
    """

    t_ns: int
    dt_s: float
    inputs: Mapping[str, tuple[int, Any] | None]
    complete: bool

    @property
    def t_s(self) -> float:
        """The tick's sim time, s."""
        return self.t_ns / NS_PER_S

    def value(self, name: str) -> Any:
        """The value of input ``name`` at this tick.

        Raises:
            KeyError: the tick has no message of ``name`` (an unknown or stale input).
        """
        entry = self.inputs[name]
        if entry is None:
            raise KeyError(f"no {name!r} message at the tick of {self.t_ns} ns")
        return entry[1]


class TickScheduler:
    """The ticks of one loop from the stamps of its inputs (module docstring).

    Args:
        rate_hz: the loop's rate.
        producer_rates_hz: per input, the rate its producer publishes at.
        lockstep: wait for complete inputs without a time limit.
        grace_s: free-running: the longest wall time a due tick waits for its inputs.
        max_backlog: the most due ticks kept when the loop falls behind.
        restart_after_s: an input stamped this much before the loop's time means the
            clock was reset (a new run): the schedule and every input start afresh.
    """

    def __init__(self, rate_hz: float, producer_rates_hz: Mapping[str, float], *,
                 lockstep: bool = False, grace_s: float = 0.005, max_backlog: int = 100,
                 restart_after_s: float = 1.0) -> None:
        if not producer_rates_hz:
            raise ValueError("a loop needs at least one input")
        if not (grace_s >= 0.0 and max_backlog >= 1 and restart_after_s > 0.0):
            raise ValueError("need grace_s >= 0, max_backlog >= 1 and restart_after_s > 0")
        self.period_ns = period_ns(rate_hz)
        self.inputs = {name: InputHistory(period_ns(rate))
                       for name, rate in producer_rates_hz.items()}
        self.lockstep = lockstep
        self.grace_s = grace_s
        self.max_backlog = max_backlog
        self._restart_ns = round(restart_after_s * NS_PER_S)
        self.missed = 0
        self.restarts = 0
        self.rejected = 0
        self.ignored_times = 0
        self._start()

    def _start(self) -> None:
        self.time_ns: int | None = None  # the newest stamp of any input
        self._next_ns: int | None = None
        self._last_run_ns: int | None = None
        self._due_since: tuple[int, float] | None = None  # (tick ns, wall s it became due)

    def defer(self, name: str, decode: Callable[[Any], Any]) -> None:
        """Input ``name`` is offered as :class:`Deferred` and decoded by ``decode`` only
        when a tick uses it (:class:`InputHistory`)."""
        self.inputs[name].decode = decode

    @property
    def next_tick_ns(self) -> int | None:
        """The next tick to run, ns; None before the first input."""
        return self._next_ns

    def offer(self, name: str, stamp_ns: int, value: Any) -> bool:
        """An input message; False if it is out of order (dropped and counted)."""
        history = self.inputs[name]
        if self.time_ns is not None and stamp_ns < self.time_ns - self._restart_ns:
            self.restarts += 1
            for other in self.inputs.values():
                other.clear()
            self._start()
        if not history.add(stamp_ns, value):
            self.rejected += 1
            return False
        if self.time_ns is None or stamp_ns > self.time_ns:
            self.time_ns = stamp_ns
        if self._next_ns is None:
            self._next_ns = -(-stamp_ns // self.period_ns) * self.period_ns
        return True

    def offer_time(self, t_ns: int) -> None:
        """Sim time has reached ``t_ns`` (a /clock message): ticks up to it become due.

        A time more than ``restart_after_s`` beyond the newest input is ignored: a clock
        jumping ahead of the data must not run a backlog of ticks on stale inputs (a dead
        producer still goes stale, well within that margin).
        """
        newest = max((h.newest_ns for h in self.inputs.values() if h.newest_ns is not None),
                     default=None)
        if newest is not None and t_ns > newest + self._restart_ns:
            self.ignored_times += 1
            return
        if self.time_ns is None or t_ns > self.time_ns:
            self.time_ns = t_ns
        if self._next_ns is None:
            self._next_ns = -(-t_ns // self.period_ns) * self.period_ns

    def complete_for(self, t_ns: int) -> bool:
        """Every input is complete for ``t_ns``."""
        return all(h.complete_for(t_ns) for h in self.inputs.values())

    def waiting_for(self) -> list[str]:
        """The inputs the next due tick still waits for (for diagnostics)."""
        t = self._next_ns
        if t is None or self.time_ns is None or t > self.time_ns:
            return []
        return [n for n, h in self.inputs.items() if not h.complete_for(t)]

    def due(self, wall_s: float, *, ready: bool = True) -> list[Tick]:
        """The ticks to run now, in order.

        ``ready`` is the node's own condition (e.g. "a goal is queued"); while it is false
        in lockstep, no tick runs.
        """
        ticks: list[Tick] = []
        if self._next_ns is None or self.time_ns is None:
            return ticks
        backlog = (self.time_ns - self._next_ns) // self.period_ns + 1
        if backlog > self.max_backlog:
            skipped = backlog - self.max_backlog
            self.missed += skipped
            self._next_ns += skipped * self.period_ns
        while self._next_ns <= self.time_ns:
            t = self._next_ns
            complete = self.complete_for(t)
            if not self._may_run(t, complete, ready, wall_s):
                break
            previous, self._last_run_ns = self._last_run_ns, t
            dt_ns = self.period_ns if previous is None else t - previous
            ticks.append(Tick(t, dt_ns / NS_PER_S,
                              {n: h.at(t) for n, h in self.inputs.items()}, complete))
            self._next_ns = t + self.period_ns
            # After a tick run without an input, the ticks already due with it share its
            # grace: a dead producer costs a backlog one grace, not one per tick (5 ms a
            # tick held a 250 Hz loop at 200 Hz until ticks were skipped).
            since = self._due_since
            carried = not complete and since is not None and self._next_ns <= self.time_ns
            self._due_since = (self._next_ns, since[1]) if carried and since else None
        return ticks

    def _may_run(self, t_ns: int, complete: bool, ready: bool, wall_s: float) -> bool:
        if self.lockstep:
            return complete and ready
        if complete:
            return True
        if self._due_since is None or self._due_since[0] != t_ns:
            self._due_since = (t_ns, wall_s)
        return wall_s - self._due_since[1] >= self.grace_s

    def wall_deadline(self) -> float | None:
        """Free-running: the wall time at which a waiting tick runs anyway; else None."""
        if self.lockstep or self._due_since is None:
            return None
        return self._due_since[1] + self.grace_s
