"""The goals of a recorded run, replayed with the position loop's own queue rules.

/goal_point appends a goal, /goal_path replaces the queue (an empty path cancels it), and
each /goal_reached pops the queued goal at its point (else the head of the queue): the
rules of ``core.goals.GoalSequence``, which the controllers use too. Goals the loop
rejected (outside its workspace) appear as never reached. Each reached goal, and the one
still active at the end, gets the :class:`Segment` of the run that belongs to it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from omni_humanoid_core.goals import GoalSequence
from omni_humanoid_tools.analysis.run_data import GoalEvent, RunData, nearest_indices


@dataclass
class GoalRecord:
    """One goal as the run handled it; times in s on the stamp clock, point in m."""

    index: int  # 1-based, in the order goals were queued
    x: float
    y: float
    sent_s: float
    reached_s: float | None = None
    cancelled: bool = False


def goal_timeline(events: Iterable[GoalEvent]) -> list[GoalRecord]:
    """Every goal queued during the run, with its reach time, replaying the queue rules.

    Example:
        >>> events = [GoalEvent(0.0, "point", ((1.0, 0.0),)),
        ...           GoalEvent(0.1, "point", ((2.0, 0.0),)),
        ...           GoalEvent(5.0, "reached", ((1.0, 0.0),), stamp_s=5.0),
        ...           GoalEvent(6.0, "path", ((0.0, 3.0),))]
        >>> [(g.index, g.reached_s, g.cancelled) for g in goal_timeline(events)]
        [(1, 5.0, False), (2, None, True), (3, None, False)]
    """
    goals: list[GoalRecord] = []
    queue = GoalSequence[GoalRecord]()

    def queued(points: Iterable[tuple[float, float]], time_s: float) -> list[GoalRecord]:
        new = [GoalRecord(len(goals) + k + 1, x, y, time_s) for k, (x, y) in enumerate(points)]
        goals.extend(new)
        return new

    for event in sorted(events, key=lambda e: e.time_s):
        if event.kind == "point":
            for goal in queued(event.points, event.time_s):
                queue.append(goal)
        elif event.kind == "path":
            for goal in queue.replace(queued(event.points, event.time_s)):
                goal.cancelled = True
        elif event.kind == "reached" and len(queue):
            ((px, py),) = event.points
            queue.pop(near=(px, py)).reached_s = event.stamp_s
    return goals


@dataclass(frozen=True)
class Segment:
    """The stretch of a run that belongs to one goal: times (s) and straight line (m)."""

    goal: GoalRecord
    t0_s: float
    t1_s: float
    start_xy: tuple[float, float]


def segments(run: RunData, goals: Sequence[GoalRecord]) -> list[Segment]:
    """The segment of each reached goal, and of the goal still active at the end.

    A goal's segment runs from the previous reach (the first: from the first goal's send
    time) to its own reach (or the end of the record); its line starts at the previous
    reached goal (the first: the ground-truth pose at the first goal's send time).
    """
    truth = run.truth
    if not goals:
        return []
    t_start = min(g.sent_s for g in goals)
    i0 = int(nearest_indices(truth.t_s, np.array([t_start]))[0])
    prev_t, prev_xy = t_start, (float(truth.x_m[i0]), float(truth.y_m[i0]))
    result: list[Segment] = []
    reached = sorted((g for g in goals if g.reached_s is not None),
                     key=lambda g: float(g.reached_s or 0.0))
    for goal in reached:
        assert goal.reached_s is not None
        result.append(Segment(goal, prev_t, goal.reached_s, prev_xy))
        prev_t, prev_xy = goal.reached_s, (goal.x, goal.y)
    active = [g for g in goals if g.reached_s is None and not g.cancelled]
    if active:
        result.append(Segment(active[0], prev_t, float(truth.t_s[-1]), prev_xy))
    return result
