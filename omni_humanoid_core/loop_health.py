"""Loop timing statistics and input freshness, pure Python (no clock is read here).

Every loop node reports its achieved rate and jitter on /diagnostics, and zeroes its
output when an input goes stale (:meth:`InputFreshness.stale_at` a tick). Both need only
the sim-time stamps the node passes in.

The achieved rate counts the ticks whose outputs were published, over the sim time they
span (:class:`LoopRateMonitor`): a stale loop that publishes its zero outputs at every
tick of its grid achieves its rate (the acceleration loop without an observer: 250 Hz of
zero commands, released in bursts by the 50 Hz /clock), and one that publishes fewer
(skipped ticks, a stalled input) is named by :meth:`LoopRateMonitor.shortfall`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from omni_humanoid_core.ticks import NS_PER_S, Tick


@dataclass
class LoopRateMonitor:
    """Achieved rate and jitter of a periodic loop over a sliding window of ticks.

    Args:
        nominal_rate_hz: the configured rate.
        window: how many recent periods are kept.
    """

    nominal_rate_hz: float
    window: int = 500
    _stamps: deque[float] = field(default_factory=deque)

    def tick(self, stamp_s: float) -> None:
        """Record one tick, stamped ``stamp_s`` (sim time), whose outputs were published."""
        self._stamps.append(stamp_s)
        while len(self._stamps) > self.window + 1:
            self._stamps.popleft()

    def achieved_rate_hz(self) -> float:
        """Mean rate over the window; NaN before two ticks."""
        if len(self._stamps) < 2:
            return math.nan
        span = self._stamps[-1] - self._stamps[0]
        return (len(self._stamps) - 1) / span if span > 0.0 else math.nan

    def shortfall(self, min_ratio: float = 0.95, min_span_s: float = 1.0) -> str:
        """A warning when the window, spanning at least ``min_span_s`` of sim time, holds
        fewer published ticks than ``min_ratio`` of the nominal rate gives; else "".

        Example:
            >>> monitor = LoopRateMonitor(250.0)
            >>> for k in range(0, 1000, 2):  # every other tick of a 250 Hz grid
            ...     monitor.tick(k * 0.004)
            >>> monitor.shortfall()
            'published 125.0 Hz of ticks, below the configured 250 Hz'
            >>> full = LoopRateMonitor(250.0)
            >>> for k in range(500):
            ...     full.tick(k * 0.004)
            >>> full.shortfall(), round(full.achieved_rate_hz(), 6)
            ('', 250.0)
        """
        if len(self._stamps) < 2 or self._stamps[-1] - self._stamps[0] < min_span_s:
            return ""
        rate = self.achieved_rate_hz()
        if rate >= min_ratio * self.nominal_rate_hz:
            return ""
        return (f"published {rate:.1f} Hz of ticks, below the configured "
                f"{self.nominal_rate_hz:g} Hz")

    def jitter_p99_ms(self) -> float:
        """99th percentile of ``|period - 1/nominal|`` in ms; NaN before two ticks."""
        if len(self._stamps) < 2:
            return math.nan
        periods = np.diff(np.fromiter(self._stamps, dtype=float))
        return float(np.percentile(np.abs(periods - 1.0 / self.nominal_rate_hz), 99) * 1e3)


@dataclass
class InputFreshness:
    """Last sim time each named input arrived; which are stale at a given time.

    An input never received counts as stale. Each input's timeout is ``timeout_s``, or
    three periods of its producer when that is longer (``producer_periods_s``), so a slow
    but healthy producer (the 10 Hz position loop) is not called stale for one late tick.
    """

    names: Iterable[str]
    timeout_s: float
    producer_periods_s: dict[str, float] = field(default_factory=dict)
    _last: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.names = tuple(self.names)
        if not self.timeout_s > 0.0:
            raise ValueError(f"timeout_s must be positive, got {self.timeout_s}")
        unknown = set(self.producer_periods_s) - set(self.names)
        if unknown:
            raise KeyError(f"producer periods for unknown inputs {sorted(unknown)}")

    def timeout_for(self, name: str) -> float:
        """The stale timeout of input ``name``, s."""
        return max(self.timeout_s, 3.0 * self.producer_periods_s.get(name, 0.0))

    def mark(self, name: str, stamp_s: float) -> None:
        """Input ``name`` arrived at sim time ``stamp_s``."""
        if name not in self.names:
            raise KeyError(f"unknown input {name!r}")
        self._last[name] = stamp_s

    def stale(self, now_s: float) -> list[str]:
        """Inputs older than the timeout at ``now_s`` (or never received)."""
        return [
            n for n in self.names
            if n not in self._last or now_s - self._last[n] > self.timeout_for(n)
        ]

    def stale_at(self, tick: Tick) -> list[str]:
        """Mark the messages ``tick`` uses, then its stale inputs, sorted: those
        :meth:`stale` at its time, and those without a message at the tick (a restarted
        schedule)."""
        for name, entry in tick.inputs.items():
            if entry is not None:
                self.mark(name, entry[0] / NS_PER_S)
        missing = {name for name, entry in tick.inputs.items() if entry is None}
        return sorted(set(self.stale(tick.t_s)) | missing)
