"""The goal metrics of a recorded run (``goals[]`` of ``metrics.json``): one row each.

From ``/sim/ground_truth`` along each goal's segment (``timeline.segments``);
:mod:`omni_humanoid_tools.analysis.metrics` composes the tables.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.goals import SAME_GOAL_M
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_tools.analysis.metric import Metric, by_key, largest, rms
from omni_humanoid_tools.analysis.run_data import Track, nearest_indices
from omni_humanoid_tools.analysis.timeline import GoalRecord, Segment


def cross_track(points_xy: FloatArray, start: Sequence[float], end: Sequence[float]) -> Any:
    """Perpendicular distance (m) of each point to the straight line through start and end.

    When start and end coincide, the distance to that point.

    Example:
        >>> cross_track(np.array([[0.5, 0.2], [2.0, -0.1]]), (0.0, 0.0), (1.0, 0.0)).tolist()
        [0.2, 0.1]
    """
    points = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    a = np.asarray(start, dtype=float)
    direction = np.asarray(end, dtype=float) - a
    length = float(np.hypot(*direction))
    rel = points - a
    if length < SAME_GOAL_M:
        return np.hypot(rel[:, 0], rel[:, 1])
    return np.abs(direction[0] * rel[:, 1] - direction[1] * rel[:, 0]) / length


@dataclass(frozen=True)
class GoalContext:
    """What the goal metrics need: the goal, its segment, and the truth along it."""

    goal: GoalRecord
    segment: Segment | None
    start_s: float
    final_error_m: float | None
    deviation_m: FloatArray
    heading_deviation_rad: FloatArray


def goal_context(truth: Track, goal: GoalRecord, segment: Segment | None, start_s: float,
                 yaw0: float) -> GoalContext:
    """The context of one goal: its final error and the truth along its segment (none
    without a segment: a goal never driven to)."""
    if segment is None:
        return GoalContext(goal, None, start_s, None, np.empty(0), np.empty(0))
    t_end = goal.reached_s if goal.reached_s is not None else float(truth.t_s[-1])
    k = int(nearest_indices(truth.t_s, np.array([t_end]))[0])
    mask = truth.window(segment.t0_s, segment.t1_s)
    return GoalContext(
        goal, segment, start_s, math.hypot(truth.x_m[k] - goal.x, truth.y_m[k] - goal.y),
        cross_track(truth.xy[mask], segment.start_xy, (goal.x, goal.y)),
        np.abs(wrap_angle(truth.yaw_rad[mask] - yaw0)))


GOAL_METRICS: tuple[Metric[GoalContext], ...] = (
    Metric("index", "", "1-based, in the order the goals were queued", lambda c: c.goal.index),
    Metric("x_m", "m", "the goal's x in `odom`", lambda c: c.goal.x),
    Metric("y_m", "m", "the goal's y in `odom`", lambda c: c.goal.y),
    Metric("reached", "", "a `/goal_reached` announced it",
           lambda c: c.goal.reached_s is not None),
    Metric("cancelled", "", "removed by a later `/goal_path`", lambda c: c.goal.cancelled),
    Metric("sent_time_s", "s", "send time (stamp clock)", lambda c: c.goal.sent_s),
    Metric("reach_time_s", "s", "reach time: the `/goal_reached` header stamp",
           lambda c: c.goal.reached_s),
    Metric("time_s", "s", "reach time minus the run's `start_time_s`",
           lambda c: None if c.goal.reached_s is None else c.goal.reached_s - c.start_s),
    Metric("final_error_m", "m", "planar distance from the goal to the ground-truth pose "
           "nearest in time to the reach stamp (the end of the record for the active "
           "unreached goal; null for goals never driven to)", lambda c: c.final_error_m,
           "final error goal {index}"),
    Metric("max_deviation_m", "m", "largest cross-track deviation over the goal's segment",
           lambda c: largest(c.deviation_m)),
    Metric("rms_deviation_m", "m", "RMS cross-track deviation over the goal's segment",
           lambda c: rms(c.deviation_m)),
    Metric("max_heading_deviation_rad", "rad",
           "largest abs(yaw - initial yaw) over the segment",
           lambda c: largest(c.heading_deviation_rad)),
    Metric("samples", "", "ground-truth samples in the segment", lambda c: len(c.deviation_m)),
)


GOAL = by_key(GOAL_METRICS)
