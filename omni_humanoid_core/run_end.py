"""Where a lockstep run ends, in sim time, from its scenario and its /goal_reached (pure).

A lockstep run ends at a sim time the scenario fixes (docs/lockstep.md#the-end): its
``end_after_last_goal_s`` after the stamp of the last goal's /goal_reached, or at its
``timeout``, whichever comes first. The plant does not step past that stamp and the
recorder writes nothing stamped after it, so two runs of one scenario and seed record
the same messages. Both learn the end the same way: the harness gives them the route's
goal count, the margin and the timeout as parameters (:class:`RunEndParam`), and each
counts the /goal_reached it receives (:class:`RunEnd`).
"""

from __future__ import annotations

from dataclasses import dataclass

from omni_humanoid_core.param_schema import NodeConfig, param
from omni_humanoid_core.ticks import NS_PER_S


@dataclass(frozen=True, kw_only=True)
class RunEndParam(NodeConfig):
    """The end of a lockstep run (the plant's and the recorder's; the harness sets them)."""

    end_goals: int = param(
        0, "Lockstep run end: the route's goal count; the run ends end_after_last_goal_s "
        "after the stamp of that many /goal_reached (0: no end by goals)", 0, 1_000_000,
        in_file=False)
    end_after_last_goal_s: float = param(
        0.5, "Lockstep run end: sim time after the last goal's /goal_reached (s)", 0.0, 3600.0,
        in_file=False)
    end_time_s: float = param(
        0.0, "Lockstep run end: the latest end, in sim time (s; the scenario's timeout); "
        "0: none", 0.0, 1e7, in_file=False)

    def run_end(self) -> RunEnd:
        """The rule these parameters describe."""
        return RunEnd(self.end_goals, self.end_after_last_goal_s, self.end_time_s)


class RunEnd:
    """The end stamp of a run: the last goal's reach plus a margin, or the timeout.

    Args:
        goals: how many /goal_reached end the route (0: the goals do not end the run).
        after_s: sim time from the last /goal_reached's stamp to the end (s).
        timeout_s: the latest end (s of sim time); 0: none.

    Raises:
        ValueError: a negative count, or a negative or non-finite time.

    Example:
        >>> end = RunEnd(goals=2, after_s=0.5, timeout_s=60.0)
        >>> end.end_ns, end.active
        (60000000000, True)
        >>> end.reached(4_600_000_000); end.end_ns
        60000000000
        >>> end.reached(10_500_000_000); end.end_ns, end.reason
        (11000000000, 'the last goal, reached at 10.500 s, plus 0.500 s')
        >>> end.after(11_000_000_000), end.after(11_002_000_000)
        (False, True)
        >>> RunEnd(goals=0, after_s=0.5, timeout_s=0.0).active
        False
    """

    def __init__(self, goals: int, after_s: float, timeout_s: float) -> None:
        if goals < 0:
            raise ValueError(f"goals must be >= 0, got {goals}")
        for name, value in (("after_s", after_s), ("timeout_s", timeout_s)):
            if not (value >= 0.0 and value < float("inf")):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        self.goals = goals
        self.after_ns = round(after_s * NS_PER_S)
        self.timeout_ns = round(timeout_s * NS_PER_S) if timeout_s > 0.0 else None
        #: Stamps of the /goal_reached received so far (ns).
        self.reached_ns: list[int] = []

    @property
    def active(self) -> bool:
        """The run has an end: a goal count or a timeout."""
        return self.goals > 0 or self.timeout_ns is not None

    def reached(self, stamp_ns: int) -> None:
        """A /goal_reached stamped ``stamp_ns`` (ns) arrived."""
        self.reached_ns.append(stamp_ns)

    @property
    def last_goal_ns(self) -> int | None:
        """The stamp of the route's last /goal_reached, once that many came (ns)."""
        if self.goals == 0 or len(self.reached_ns) < self.goals:
            return None
        return self.reached_ns[self.goals - 1]

    @property
    def end_ns(self) -> int | None:
        """The end stamp known now (ns): the timeout until the last goal, then the earlier
        of the two; None while neither is known."""
        ends = [] if self.timeout_ns is None else [self.timeout_ns]
        if self.last_goal_ns is not None:
            ends.append(self.last_goal_ns + self.after_ns)
        return min(ends) if ends else None

    @property
    def reason(self) -> str:
        """Why the run ends at :attr:`end_ns`, in words."""
        last, end = self.last_goal_ns, self.end_ns
        if end is None:
            return ""
        if last is not None and end == last + self.after_ns:
            return (f"the last goal, reached at {last / NS_PER_S:.3f} s, plus "
                    f"{self.after_ns / NS_PER_S:.3f} s")
        return f"the timeout, {end / NS_PER_S:.3f} s"

    def after(self, stamp_ns: int) -> bool:
        """``stamp_ns`` (ns) lies after the end known now."""
        end = self.end_ns
        return end is not None and stamp_ns > end
