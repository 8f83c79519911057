"""The metrics of a recorded run: one table of (key, unit, meaning, function) per level.

Every number of ``metrics.json`` is a :class:`Metric` of one of four tables: the run
(:data:`RUN_METRICS`), each goal (:data:`GOAL_METRICS`), the observer's error against
ground truth (:data:`OBSERVER_METRICS`) and each loop's timing (:data:`LOOP_METRICS`).
Computing (:func:`compute_metrics`), the summary (:func:`format_metrics`), the comparison
table (``comparison.py``) and the docs table (:func:`metrics_markdown`, checked against
docs/recording.md) all read these tables, so a metric is named once. All of them come
from ``/sim/ground_truth`` and recorded stamps, never from the controller's own estimate
(the time-optimal bound also from the run's limits, :func:`run_data.run_limits`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Generic, TypeVar

import numpy as np

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.goals import SAME_GOAL_M
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_ros.topics import LOOP_OUTPUT_TOPICS
from omni_humanoid_tools.analysis.run_data import RunData, Track, nearest_indices
from omni_humanoid_tools.analysis.time_bound import time_optimal_bound_s
from omni_humanoid_tools.analysis.timeline import GoalRecord, Segment, goal_timeline, segments

#: The loops whose output is /wheel_cmd: pid_baseline shares it with acceleration_loop.
_SHARED_OUTPUT_LOOPS = {"pid_baseline": "acceleration_loop"}

C = TypeVar("C")


@dataclass(frozen=True)
class Metric(Generic[C]):
    """One metric: its metrics.json key, unit, meaning and how it is computed.

    Attributes:
        key: the metrics.json key (its unit is in the name, e.g. ``final_error_m``).
        unit: the unit as printed (``""`` for counts, flags and names).
        meaning: one line for docs/recording.md.
        compute: the value from the level's context; None when it cannot be computed.
        label: the row label in ``omni-humanoid compare``; ``""`` keeps it out of the table.
        digits: decimals in that table.
    """

    key: str
    unit: str
    meaning: str
    compute: Callable[[C], Any]
    label: str = ""
    digits: int = 4


def _rms(values: FloatArray) -> float | None:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else None


def _max(values: FloatArray) -> float | None:
    return float(np.max(values)) if len(values) else None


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


# --------------------------------------------------------------------------- goals


@dataclass(frozen=True)
class GoalContext:
    """What the goal metrics need: the goal, its segment, and the truth along it."""

    goal: GoalRecord
    segment: Segment | None
    start_s: float
    final_error_m: float | None
    deviation_m: FloatArray
    heading_deviation_rad: FloatArray


def _goal_context(truth: Track, goal: GoalRecord, segment: Segment | None, start_s: float,
                  yaw0: float) -> GoalContext:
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
           lambda c: _max(c.deviation_m)),
    Metric("rms_deviation_m", "m", "RMS cross-track deviation over the goal's segment",
           lambda c: _rms(c.deviation_m)),
    Metric("max_heading_deviation_rad", "rad",
           "largest abs(yaw - initial yaw) over the segment",
           lambda c: _max(c.heading_deviation_rad)),
    Metric("samples", "", "ground-truth samples in the segment", lambda c: len(c.deviation_m)),
)


# --------------------------------------------------------------------------- observer


@dataclass(frozen=True)
class ObserverErrors:
    """Observer minus ground truth at each observer sample (nearest truth sample in time)."""

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    yaw_rad: FloatArray


def observer_errors(run: RunData, window_s: tuple[float, float] | None = None
                    ) -> ObserverErrors | None:
    """The observer's errors inside the ground-truth span, or inside ``window_s`` (s, stamp
    clock) within it; None without /observer/odom there."""
    obs, truth = run.observer, run.truth
    if obs is None:
        return None
    first, last = truth.t_s[0], truth.t_s[-1]
    if window_s is not None:
        first, last = max(first, window_s[0]), min(last, window_s[1])
    inside = (obs.t_s >= first) & (obs.t_s <= last)
    if not inside.any():
        return None
    k = nearest_indices(truth.t_s, obs.t_s[inside])
    return ObserverErrors(obs.t_s[inside], obs.x_m[inside] - truth.x_m[k],
                          obs.y_m[inside] - truth.y_m[k],
                          wrap_angle(obs.yaw_rad[inside] - truth.yaw_rad[k]))


OBSERVER_METRICS: tuple[Metric[ObserverErrors], ...] = (
    Metric("samples", "", "observer samples compared", lambda e: len(e.t_s)),
    Metric("x_rms_m", "m", "RMS error of x", lambda e: _rms(e.x_m)),
    Metric("x_max_m", "m", "max abs error of x", lambda e: _max(np.abs(e.x_m))),
    Metric("y_rms_m", "m", "RMS error of y", lambda e: _rms(e.y_m)),
    Metric("y_max_m", "m", "max abs error of y", lambda e: _max(np.abs(e.y_m))),
    Metric("position_rms_m", "m", "RMS of the planar position error",
           lambda e: _rms(np.hypot(e.x_m, e.y_m)), "observer RMS position error"),
    Metric("yaw_rms_rad", "rad", "RMS yaw error (wrapped)", lambda e: _rms(e.yaw_rad),
           "observer RMS yaw error"),
    Metric("yaw_max_rad", "rad", "max abs yaw error (wrapped)",
           lambda e: _max(np.abs(e.yaw_rad))),
)


# --------------------------------------------------------------------------- loops


@dataclass(frozen=True)
class Periods:
    """A loop's output stamps (s, sorted), its configured rate and its periods.

    ``periods_s`` and ``jitter_ms`` are empty with fewer than two distinct stamps. Jitter
    is ``|period - nominal|``; the nominal period is ``1/configured_rate_hz``, or the
    median period when no rate is configured.
    """

    topic: str
    configured_rate_hz: float | None
    stamps_s: FloatArray
    periods_s: FloatArray
    jitter_ms: FloatArray
    nominal_s: float | None = None

    @classmethod
    def of(cls, stamps_s: FloatArray, configured_rate_hz: float | None, topic: str = ""
           ) -> Periods:
        """The periods of ``stamps_s`` (any order)."""
        stamps = np.sort(np.asarray(stamps_s, dtype=float))
        if len(stamps) < 2 or stamps[-1] <= stamps[0]:
            return cls(topic, configured_rate_hz, stamps, np.empty(0), np.empty(0))
        periods = np.diff(stamps)
        nominal = (1.0 / configured_rate_hz if configured_rate_hz
                   else float(np.median(periods)))
        return cls(topic, configured_rate_hz, stamps, periods, np.abs(periods - nominal) * 1e3,
                   nominal)


def _missed_ticks(p: Periods) -> int:
    nominal = p.nominal_s
    if nominal is None:
        return 0
    gaps = p.periods_s[p.periods_s >= 1.5 * nominal]
    return int(np.sum(np.round(gaps / nominal) - 1))


def _when_periodic(f: Callable[[Periods], Any]) -> Callable[[Periods], float | None]:
    return lambda p: float(f(p)) if len(p.periods_s) else None


LOOP_METRICS: tuple[Metric[Periods], ...] = (
    Metric("output_topic", "", "its `LOOP_OUTPUT_TOPICS` entry, whose header stamps time it",
           lambda p: p.topic),
    Metric("configured_rate_hz", "Hz",
           "`configured_rate_hz` of its `/diagnostics` status (name = node name)",
           lambda p: p.configured_rate_hz),
    Metric("samples", "", "output messages", lambda p: len(p.stamps_s)),
    Metric("achieved_rate_hz", "Hz", "(samples - 1) / stamp span",
           _when_periodic(lambda p: (len(p.stamps_s) - 1) / (p.stamps_s[-1] - p.stamps_s[0]))),
    Metric("period_mean_ms", "ms", "mean period",
           _when_periodic(lambda p: np.mean(p.periods_s) * 1e3)),
    Metric("period_std_ms", "ms", "standard deviation of the periods",
           _when_periodic(lambda p: np.std(p.periods_s) * 1e3)),
    Metric("jitter_mean_ms", "ms", "mean of abs(period - nominal period)",
           _when_periodic(lambda p: np.mean(p.jitter_ms))),
    Metric("jitter_p99_ms", "ms", "99th percentile of abs(period - nominal period)",
           _when_periodic(lambda p: np.percentile(p.jitter_ms, 99))),
    Metric("jitter_max_ms", "ms", "largest abs(period - nominal period)",
           _when_periodic(lambda p: np.max(p.jitter_ms))),
    Metric("duplicate_ticks", "", "outputs stamped like the one before them",
           lambda p: int(np.sum(p.periods_s <= 0.0))),
    Metric("missed_ticks", "", "ticks missing in gaps of 1.5 nominal periods or more",
           lambda p: _missed_ticks(p)),
    Metric("longest_gap_ms", "ms", "the longest period", _when_periodic(
        lambda p: np.max(p.periods_s) * 1e3)),
)


def period_statistics(stamps_s: FloatArray, nominal_rate_hz: float | None) -> dict[str, Any]:
    """Achieved rate and jitter of a periodic output from its header stamps.

    Returns:
        ``samples``; ``achieved_rate_hz`` ((n-1)/span, Hz); ``period_mean_ms``,
        ``period_std_ms``, ``jitter_mean_ms``, ``jitter_p99_ms``, ``jitter_max_ms`` (ms).
        Values are None with fewer than two distinct stamps.

    Example:
        >>> s = period_statistics(np.array([0.0, 0.01, 0.021, 0.03]), 100.0)
        >>> round(s["achieved_rate_hz"], 3), round(s["jitter_max_ms"], 3)
        (100.0, 1.0)
    """
    periods = Periods.of(stamps_s, nominal_rate_hz)
    return {m.key: m.compute(periods) for m in LOOP_METRICS[2:]}


def reported_loops(run: RunData) -> list[str]:
    """The loops that ran: those reporting in /diagnostics, else those with output.

    /wheel_cmd is the output of both pid_baseline and acceleration_loop; without
    diagnostics it counts for pid_baseline only if the acceleration loop left no output.
    """
    loops = [n for n in LOOP_OUTPUT_TOPICS if n in run.configured_rates_hz]
    if loops:
        return loops
    with_output = [n for n, topic in LOOP_OUTPUT_TOPICS.items()
                   if len(run.loop_stamps_s.get(topic, ())) >= 2]
    return [n for n in with_output if _SHARED_OUTPUT_LOOPS.get(n) not in with_output]


# --------------------------------------------------------------------------- the run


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
    contexts = [_goal_context(truth, g, segs.get(g.index), start, yaw0) for g in goals]
    return RunContext(run, contexts, start, yaw0)


def _peak_acceleration(c: RunContext) -> float | None:
    t, ax, ay = c.run.truth.acceleration()
    return _max(np.hypot(ax, ay)) if len(t) >= 3 else None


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
    return _rms(np.hypot(track.x_m[k] - reference.x[during], track.y_m[k] - reference.y[during]))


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
           lambda c: _max(np.array([g.final_error_m for g in c.goals
                                    if g.goal.reached_s is not None])), "max final error"),
    Metric("max_deviation_m", "m", "largest cross-track deviation over all segments",
           lambda c: _max(c.deviation_m), "max cross-track deviation"),
    Metric("rms_deviation_m", "m", "RMS cross-track deviation over the samples of all segments",
           lambda c: _rms(c.deviation_m), "RMS cross-track deviation"),
    Metric("max_heading_deviation_rad", "rad",
           "largest abs(yaw - yaw at `start_time_s`) after the start",
           lambda c: _max(np.abs(wrap_angle(
               c.run.truth.yaw_rad[c.run.truth.t_s >= c.start_s] - c.yaw0)))),
    Metric("peak_speed_mps", "m/s", "largest planar ground-truth speed",
           lambda c: _max(np.hypot(c.run.truth.vx_mps, c.run.truth.vy_mps)), "peak speed", 3),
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


# --------------------------------------------------------------------------- output


def value_text(metric: Metric[Any], value: Any, *, digits: int | None = None,
               unit: bool = True) -> str:
    """A metric's value as text: ``n/a`` for None, with its unit unless ``unit`` is false."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        text = f"{value:.{metric.digits if digits is None else digits}f}"
    else:
        text = str(value)
    return f"{text} {metric.unit}" if unit and metric.unit else text


def _by_key(table: Sequence[Metric[C]]) -> dict[str, Metric[C]]:
    return {m.key: m for m in table}


RUN = _by_key(RUN_METRICS)
GOAL = _by_key(GOAL_METRICS)
OBSERVER = _by_key(OBSERVER_METRICS)
LOOP = _by_key(LOOP_METRICS)
