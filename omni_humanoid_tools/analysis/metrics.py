"""The metrics of a recorded run: the run's own table, and all four tables composed.

Every number of ``metrics.json`` is a :class:`~omni_humanoid_tools.analysis.metric.Metric`
of one of four tables: the run (:data:`RUN_METRICS`, here), each goal (``GOAL_METRICS``,
:mod:`~omni_humanoid_tools.analysis.goal_metrics`), the observer's error against ground
truth (``OBSERVER_METRICS``, :mod:`~omni_humanoid_tools.analysis.observer_metrics`) and
each loop's timing (``LOOP_METRICS``, :mod:`~omni_humanoid_tools.analysis.loop_metrics`).
Computing (:func:`compute_metrics`), the summary (``report.format_metrics``), the
comparison table (``comparison.py``) and the docs table (``report.metrics_markdown``,
checked against docs/recording.md) all read these tables, so a metric is named once. All
of them come from ``/sim/ground_truth`` and recorded stamps, never from the controller's
own estimate (the time-optimal bound also from the run's limits,
:func:`run_data.run_limits`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_ros.topics import LOOP_OUTPUT_TOPICS
from omni_humanoid_tools.analysis.goal_metrics import GOAL_METRICS, GoalContext, goal_context
from omni_humanoid_tools.analysis.loop_metrics import LOOP_METRICS, Periods, reported_loops
from omni_humanoid_tools.analysis.metric import Metric, by_key, largest, rms
from omni_humanoid_tools.analysis.observer_metrics import OBSERVER_METRICS, observer_errors
from omni_humanoid_tools.analysis.run_data import RunData, Track, nearest_indices
from omni_humanoid_tools.analysis.time_bound import time_optimal_bound_s
from omni_humanoid_tools.analysis.timeline import GoalRecord, goal_timeline, segments


@dataclass(frozen=True)
class RunContext:
    """What the run metrics need: the run, its goals and their contexts."""

    run: RunData
    goals: list[GoalContext]
    start_s: float
    yaw0: float

    @property
    def reached(self) -> list[GoalRecord]:
        """The goals reached."""
        return [c.goal for c in self.goals if c.goal.reached_s is not None]

    @property
    def all_reached(self) -> bool:
        """Every goal that was not cancelled was reached (and there was one)."""
        return bool(self.goals) and len(self.reached) == sum(
            not g.goal.cancelled for g in self.goals)

    @property
    def deviation_m(self) -> FloatArray:
        """Cross-track deviation over the samples of all segments (m)."""
        parts = [c.deviation_m for c in self.goals if c.segment is not None]
        return np.concatenate(parts) if parts else np.empty(0)

    @property
    def total_time_s(self) -> float | None:
        """Last reach time minus the start (s); None if no goal was reached."""
        if not self.reached:
            return None
        return max(float(g.reached_s or 0.0) for g in self.reached) - self.start_s

    @cached_property
    def time_bound_s(self) -> float | None:
        """The time-optimal bound (s) through the reached goals, in the order reached.

        From the ground-truth position at the start (the first reached goal's segment
        start) with the heading held at ``yaw0``, under the run's limits; None if no goal
        was reached or the run has no limits.
        """
        limits = self.run.limits
        route = sorted((c.segment for c in self.goals
                        if c.segment is not None and c.goal.reached_s is not None),
                       key=lambda s: s.t1_s)
        if limits is None or not route:
            return None
        return time_optimal_bound_s(route[0].start_xy, [(s.goal.x, s.goal.y) for s in route],
                                    self.yaw0, limits.max_velocity, limits.max_acceleration)

    @cached_property
    def truth_gaps(self) -> tuple[int, float | None]:
        """:func:`truth_gaps` of the ground truth (two metrics read it)."""
        return truth_gaps(self.run.truth.t_s)

    @property
    def time_ratio(self) -> float | None:
        """``total_time_s / time_bound_s``; None if either is None or the bound is 0."""
        total, bound = self.total_time_s, self.time_bound_s
        return None if total is None or not bound else total / bound


def run_context(run: RunData) -> RunContext:
    """The goals replayed, their segments and the start of the run."""
    truth = run.truth
    goals = goal_timeline(run.events)
    segs = {s.goal.index: s for s in segments(run, goals)}
    start = min((g.sent_s for g in goals), default=float(truth.t_s[0]))
    yaw0 = float(truth.yaw_rad[int(nearest_indices(truth.t_s, np.array([start]))[0])])
    contexts = [goal_context(truth, g, segs.get(g.index), start, yaw0) for g in goals]
    return RunContext(run, contexts, start, yaw0)


def _peak_acceleration(c: RunContext) -> float | None:
    t, ax, ay = c.run.truth.acceleration()
    return largest(np.hypot(ax, ay)) if len(t) >= 3 else None


def truth_gaps(t_s: FloatArray) -> tuple[int, float | None]:
    """(samples missing, longest interval s) of the ground-truth stamps ``t_s``.

    The period is the median interval; each interval of 1.5 periods or more misses
    round(interval / period) - 1 samples.

    Example:
        >>> truth_gaps(np.array([0.0, 0.004, 0.008, 0.02, 0.024]))
        (2, 0.012)
    """
    if len(t_s) < 2:
        return 0, None
    intervals = np.diff(t_s)
    period = float(np.median(intervals))
    gaps = intervals[intervals >= 1.5 * period]
    return int(np.sum(np.round(gaps / period) - 1)), round(float(intervals.max()), 9)


def _reference_rms(c: RunContext, track: Track | None) -> float | None:
    """RMS planar distance of ``track`` to the reference over the route (module table)."""
    reference = c.run.reference_pose
    if reference is None or track is None or c.total_time_s is None:
        return None
    during = (reference.t_s >= c.start_s) & (reference.t_s <= c.start_s + c.total_time_s)
    if not during.any():
        return None
    k = nearest_indices(track.t_s, reference.t_s[during])
    return rms(np.hypot(track.x_m[k] - reference.x[during], track.y_m[k] - reference.y[during]))


RUN_METRICS: tuple[Metric[RunContext], ...] = (
    Metric("bag", "", "bag directory name", lambda c: c.run.name),
    Metric("controller", "", "`custom_data.controller`, or null",
           lambda c: c.run.controller or None),
    Metric("goal_count", "", "goals queued during the run (cancelled ones included)",
           lambda c: len(c.goals)),
    Metric("reached_count", "", "goals reached", lambda c: len(c.reached)),
    Metric("all_reached", "", "every goal that was not cancelled was reached",
           lambda c: c.all_reached),
    Metric("start_time_s", "s", "send time of the first goal (stamp clock)",
           lambda c: c.start_s),
    Metric("total_time_s", "s", "last reach time minus `start_time_s` (null if none reached)",
           lambda c: c.total_time_s, "time to finish", 2),
    Metric("time_optimal_bound_s", "s",
           "least time for the route through the reached goals (the whole route when "
           "`all_reached`), stopping at each, heading held at the yaw at `start_time_s`: per "
           "segment (the first from the ground-truth position at `start_time_s`) and body "
           "axis the rest-to-rest trapezoid d/v + v/a (2 sqrt(d/a) when d < v²/a) under "
           "`bound_max_velocity` and `bound_max_acceleration`, the slowest axis, summed over "
           "the segments (null if none reached)",
           lambda c: c.time_bound_s, "time-optimal bound", 2),
    Metric("time_ratio", "", "`total_time_s` / `time_optimal_bound_s` (null if either is null)",
           lambda c: c.time_ratio, "time / bound", 2),
    Metric("bound_limits_source", "", "where the bound's limits come from: `params.yaml` "
           "(the run directory's record of every node's parameters, written by `omni-humanoid "
           "run`), else `config/cascade.yaml` (the shipped `/**` defaults: a bag without the "
           "record, e.g. recorded by hand); null if neither has them",
           lambda c: c.run.limits_source),
    Metric("bound_max_velocity", "m/s, m/s, rad/s", "the bound's per-axis (x, y, yaw) "
           "max_velocity: the smallest of the controller's loops (position, velocity and "
           "acceleration loop; pid_baseline)",
           lambda c: None if c.run.limits is None else list(c.run.limits.max_velocity)),
    Metric("bound_max_acceleration", "m/s², m/s², rad/s²", "the bound's per-axis (x, y, yaw) "
           "max_acceleration, taken like `bound_max_velocity`",
           lambda c: None if c.run.limits is None else list(c.run.limits.max_acceleration)),
    Metric("duration_s", "s", "span of the ground-truth stamps",
           lambda c: float(c.run.truth.t_s[-1] - c.run.truth.t_s[0])),
    Metric("truth_missing_samples", "", "ground-truth samples missing from the bag: each "
           "interval of 1.5 median periods or more counts its periods less one. Not 0: the "
           "recorder lost messages (a machine loaded past its cores), and the metrics near "
           "a gap come from samples further away", lambda c: c.truth_gaps[0]),
    Metric("truth_longest_gap_s", "s", "longest interval between two ground-truth stamps "
           "(the plant's period, 0.004, when none is missing)",
           lambda c: c.truth_gaps[1]),
    Metric("max_final_error_m", "m", "largest `final_error_m` of the reached goals",
           lambda c: largest(np.array([g.final_error_m for g in c.goals
                                    if g.goal.reached_s is not None])), "max final error"),
    Metric("max_deviation_m", "m", "largest cross-track deviation over all segments",
           lambda c: largest(c.deviation_m), "max cross-track deviation"),
    Metric("rms_deviation_m", "m", "RMS cross-track deviation over the samples of all segments",
           lambda c: rms(c.deviation_m), "RMS cross-track deviation"),
    Metric("max_heading_deviation_rad", "rad",
           "largest abs(yaw - yaw at `start_time_s`) after the start",
           lambda c: largest(np.abs(wrap_angle(
               c.run.truth.yaw_rad[c.run.truth.t_s >= c.start_s] - c.yaw0)))),
    Metric("peak_speed_mps", "m/s", "largest planar ground-truth speed",
           lambda c: largest(np.hypot(c.run.truth.vx_mps, c.run.truth.vy_mps)), "peak speed", 3),
    Metric("peak_acceleration_mps2", "m/s²", "largest planar acceleration, the ground-truth "
           "`odom` velocity differentiated over its stamps", _peak_acceleration,
           "peak acceleration", 3),
    Metric("reference_rms_m", "m", "RMS planar distance from the ground truth to the "
           "`/cascade/reference` pose, at every reference point (the 20 ms grid) from "
           "`start_time_s` to the last reach (null without a reference)",
           lambda c: _reference_rms(c, c.run.truth), "RMS error to the reference"),
    Metric("reference_estimate_rms_m", "m", "the same for the observer's estimate: the "
           "controller's own share of `reference_rms_m`, the rest is the observer's error",
           lambda c: _reference_rms(c, c.run.observer), "RMS estimate error to the reference"),
    Metric("max_wheel_cmd_radps", "rad/s",
           "largest abs(velocity) in `/wheel_cmd` (null without it)",
           lambda c: c.run.wheel_cmd_max_radps, "max wheel command", 3),
)


def compute_metrics(run: RunData) -> dict[str, Any]:
    """The metrics of one run: every table's keys (docs/recording.md lists them)."""
    context = run_context(run)
    # Over the route, from the first goal sent to the last reached, when every goal was
    # reached: the time a run goes on after it depends on when the harness stops it, so
    # a lockstep run's metrics would not repeat otherwise. The whole run else.
    route = context.total_time_s
    errors = observer_errors(run, (context.start_s, context.start_s + route)
                             if context.all_reached and route is not None else None)
    loops = {}
    for node in reported_loops(run):
        topic = LOOP_OUTPUT_TOPICS[node]
        periods = Periods.of(run.loop_stamps_s.get(topic, np.empty(0)),
                             run.configured_rates_hz.get(node), topic)
        loops[node] = {m.key: m.compute(periods) for m in LOOP_METRICS}
    return {
        **{m.key: m.compute(context) for m in RUN_METRICS},
        "goals": [{m.key: m.compute(g) for m in GOAL_METRICS} for g in context.goals],
        "observer": (None if errors is None
                     else {m.key: m.compute(errors) for m in OBSERVER_METRICS}),
        "loops": loops,
    }


RUN = by_key(RUN_METRICS)
