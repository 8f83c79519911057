"""The order in which the observer takes its sensor samples: by stamp, never by arrival.

The encoders and the IMU are two streams, each in stamp order. :class:`SampleMerge`
releases their samples in one order, by stamp, and at equal stamps in the streams' given
order (the IMU first, so the encoder update sees this instant's yaw). A sample at stamp
``s`` is released once every stream has delivered a sample stamped ``s`` or later (none
of them can still deliver one before it); the stamp ``s`` is then *complete* and the
observer publishes its estimate for it.

In lockstep a stream that has not caught up is waited for. Free-running, a stream that
lags by more than ``grace_s`` of wall time is passed over (its samples are taken when
they come; one older than what was released is dropped and counted), so a dead sensor
costs the other stream at most that delay. The passed-over stream's sample of the stamp
just released, when it comes, is released again as a *repeat*: the observer takes it,
but the estimate of that stamp has been published already.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Released:
    """Samples released together: those of one stamp, in the streams' order.

    Attributes:
        stamp_ns: their stamp.
        samples: (stream, value) pairs.
        complete: every stream had reached the stamp (false when one was passed over).
        repeat: the stamp was released before, without these samples (they came after
            their stream was passed over).
    """

    stamp_ns: int
    samples: tuple[tuple[str, Any], ...]
    complete: bool
    repeat: bool = False


class SampleMerge:
    """Merge in-order streams by stamp (module docstring).

    Args:
        streams: the stream names, in the order samples of equal stamps are taken.
        lockstep: wait for every stream without a time limit.
        grace_s: free-running: the longest wall time a sample waits for the other streams.
    """

    def __init__(self, streams: Sequence[str], *, lockstep: bool = False,
                 grace_s: float = 0.005) -> None:
        if len(set(streams)) != len(streams) or not streams:
            raise ValueError(f"streams must be distinct names, got {list(streams)}")
        self.streams = tuple(streams)
        self.lockstep = lockstep
        self.grace_s = grace_s
        self._pending: dict[str, deque[tuple[int, Any]]] = {s: deque() for s in streams}
        self._newest: dict[str, int | None] = dict.fromkeys(streams)
        self._released_ns: int | None = None
        self._waiting_since: tuple[int, float] | None = None
        self.dropped = dict.fromkeys(streams, 0)

    def push(self, stream: str, stamp_ns: int, value: Any) -> bool:
        """A sample; False (dropped, counted) if not after the stream's previous one or
        older than a stamp already released."""
        newest = self._newest[stream]
        late = self._released_ns is not None and stamp_ns < self._released_ns
        if (newest is not None and stamp_ns <= newest) or late:
            self.dropped[stream] += 1
            return False
        self._newest[stream] = stamp_ns
        self._pending[stream].append((stamp_ns, value))
        return True

    @property
    def released_ns(self) -> int | None:
        """The stamp released last, ns; None before the first."""
        return self._released_ns

    def lagging(self, stamp_ns: int) -> list[str]:
        """The streams that have not yet reached ``stamp_ns``."""
        behind = []
        for stream in self.streams:
            newest = self._newest[stream]
            if newest is None or newest < stamp_ns:
                behind.append(stream)
        return behind

    def release(self, wall_s: float) -> list[Released]:
        """Every stamp that can be taken now, oldest first."""
        out: list[Released] = []
        while True:
            heads = [q[0][0] for q in self._pending.values() if q]
            if not heads:
                return out
            stamp = min(heads)
            lagging = self.lagging(stamp)
            if lagging and not self._passed_over(stamp, wall_s):
                return out
            samples = []
            for stream in self.streams:
                queue = self._pending[stream]
                if queue and queue[0][0] == stamp:
                    samples.append((stream, queue.popleft()[1]))
            repeat = stamp == self._released_ns
            self._released_ns = stamp
            self._waiting_since = None
            out.append(Released(stamp, tuple(samples), not lagging, repeat))

    def _passed_over(self, stamp_ns: int, wall_s: float) -> bool:
        if self.lockstep:
            return False
        if self._waiting_since is None or self._waiting_since[0] != stamp_ns:
            self._waiting_since = (stamp_ns, wall_s)
        return wall_s - self._waiting_since[1] >= self.grace_s

    def wall_deadline(self) -> float | None:
        """Free-running: when a waiting sample is released anyway; else None."""
        if self.lockstep or self._waiting_since is None:
            return None
        return self._waiting_since[1] + self.grace_s
