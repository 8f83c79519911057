"""Metrics of a recorded run, computed from the bag alone (numpy; no ROS graph, no rclpy).

:func:`analyze` reads a bag, computes :func:`compute_metrics`, and writes ``metrics.json`` and
``figures/*.png`` into the bag directory. Every key of metrics.json is listed, with its unit,
in docs/recording.md.

Clocks: every time is on the header-stamp clock (sim time in a simulated run), in seconds.
A goal message's send time is its log time mapped onto that clock through the ground-truth
messages (their log time against their stamp), so the metrics do not depend on whether the
recorder ran on sim time or on the system clock.

Goals: /goal_point appends a goal, /goal_path replaces the queue (an empty path cancels it),
and each /goal_reached pops the queued goal at its point (else the head of the queue), the
same rules as the position loop. Goals the loop rejected (outside its workspace) appear as
never reached.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omni_humanoid_control.core.checks import FloatArray
from omni_humanoid_control.core.kinematics import wrap_angle
from omni_humanoid_ros.topics import (
    ACCEL_REF,
    DIAGNOSTICS,
    GOAL_PATH,
    GOAL_POINT,
    GOAL_REACHED,
    GROUND_TRUTH,
    LOOP_OUTPUT_TOPICS,
    OBSERVER_ODOM,
    VELOCITY_REF,
    WHEEL_CMD,
)
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.errors import BagInputError

METRICS_FILE = "metrics.json"
FIGURES_DIR = "figures"
#: Two goal points closer than this are the same goal (m).
SAME_GOAL_M = 1e-6
#: Frames in which a twist or acceleration is already expressed in the world frame.
WORLD_FRAMES = ("", "odom", "map", "world")
#: The loops whose output is /wheel_cmd: pid_baseline shares it with acceleration_loop.
_SHARED_OUTPUT_LOOPS = {"pid_baseline": "acceleration_loop"}
_STAMP = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


# --------------------------------------------------------------------------- pure helpers


def yaw_from_quaternion(x: Any, y: Any, z: Any, w: Any) -> Any:
    """Yaw (rad, about z) of quaternions (x, y, z, w), elementwise.

    Example:
        >>> round(float(yaw_from_quaternion(0.0, 0.0, math.sin(0.3), math.cos(0.3))), 6)
        0.6
    """
    x, y, z, w = (np.asarray(v, dtype=float) for v in (x, y, z, w))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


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


def nearest_indices(sorted_times: FloatArray, query: FloatArray) -> Any:
    """For each query time, the index of the nearest of ``sorted_times`` (ascending).

    Example:
        >>> nearest_indices(np.array([0.0, 1.0, 2.0]), np.array([0.4, 0.6, 5.0])).tolist()
        [0, 1, 2]
    """
    times = np.asarray(sorted_times, dtype=float)
    q = np.asarray(query, dtype=float)
    right = np.clip(np.searchsorted(times, q), 1, max(len(times) - 1, 1))
    left = right - 1
    if len(times) == 1:
        return np.zeros(len(q), dtype=int)
    pick_left = np.abs(q - times[left]) <= np.abs(times[right] - q)
    return np.where(pick_left, left, right)


def period_statistics(stamps_s: FloatArray, nominal_rate_hz: float | None) -> dict[str, Any]:
    """Achieved rate and jitter of a periodic output from its header stamps.

    Jitter is ``|period - nominal|``; the nominal period is ``1/nominal_rate_hz``, or the
    median period when no rate is configured.

    Returns:
        ``samples``; ``achieved_rate_hz`` ((n-1)/span, Hz); ``period_mean_ms``,
        ``period_std_ms``, ``jitter_mean_ms``, ``jitter_p99_ms``, ``jitter_max_ms`` (ms).
        Values are None with fewer than two distinct stamps.

    Example:
        >>> s = period_statistics(np.array([0.0, 0.01, 0.021, 0.03]), 100.0)
        >>> round(s["achieved_rate_hz"], 3), round(s["jitter_max_ms"], 3)
        (100.0, 1.0)
    """
    stamps = np.sort(np.asarray(stamps_s, dtype=float))
    result: dict[str, Any] = {"samples": len(stamps)}
    keys = ("achieved_rate_hz", "period_mean_ms", "period_std_ms", "jitter_mean_ms",
            "jitter_p99_ms", "jitter_max_ms")
    if len(stamps) < 2 or stamps[-1] <= stamps[0]:
        return result | dict.fromkeys(keys)
    periods = np.diff(stamps)
    nominal = 1.0 / nominal_rate_hz if nominal_rate_hz else float(np.median(periods))
    jitter_ms = np.abs(periods - nominal) * 1e3
    return result | {
        "achieved_rate_hz": float((len(stamps) - 1) / (stamps[-1] - stamps[0])),
        "period_mean_ms": float(np.mean(periods) * 1e3),
        "period_std_ms": float(np.std(periods) * 1e3),
        "jitter_mean_ms": float(np.mean(jitter_ms)),
        "jitter_p99_ms": float(np.percentile(jitter_ms, 99)),
        "jitter_max_ms": float(np.max(jitter_ms)),
    }


def _rms(values: FloatArray) -> float | None:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else None


def _max(values: FloatArray) -> float | None:
    return float(np.max(values)) if len(values) else None


# --------------------------------------------------------------------------- run data


@dataclass
class Track:
    """A planar pose track: stamps (s), x, y (m), yaw (rad), world velocity (m/s)."""

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    yaw_rad: FloatArray
    vx_mps: FloatArray
    vy_mps: FloatArray
    log_s: FloatArray  # recorder log time of each sample (s)

    @property
    def xy(self) -> FloatArray:
        """(N, 2) positions (m)."""
        return np.column_stack([self.x_m, self.y_m])

    def window(self, t0_s: float, t1_s: float) -> NDArray[np.bool_]:
        """Mask of the samples with t0 <= t <= t1."""
        return (self.t_s >= t0_s) & (self.t_s <= t1_s)

    def acceleration(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(t, ax, ay): the world velocity differentiated over distinct stamps (m/s^2)."""
        t, keep = np.unique(self.t_s, return_index=True)
        if len(t) < 3:
            return t, np.zeros(len(t)), np.zeros(len(t))
        return t, np.gradient(self.vx_mps[keep], t), np.gradient(self.vy_mps[keep], t)


@dataclass
class Reference:
    """A commanded planar vector (velocity or acceleration) in the world frame."""

    t_s: FloatArray
    x: FloatArray
    y: FloatArray


@dataclass(frozen=True)
class GoalEvent:
    """A goal message: its time (s, stamp clock), kind and points (m)."""

    time_s: float
    kind: str  # "point", "path" or "reached"
    points: tuple[tuple[float, float], ...]
    stamp_s: float = 0.0  # header stamp (the reach time of a "reached" event)


@dataclass
class Goal:
    """One goal as the run handled it; times in s on the stamp clock."""

    index: int  # 1-based, in the order goals were queued
    x_m: float
    y_m: float
    sent_s: float
    reached_s: float | None = None
    cancelled: bool = False


@dataclass
class RunData:
    """What the metrics and figures need from one bag."""

    name: str
    controller: str
    truth: Track
    observer: Track | None
    events: list[GoalEvent]
    loop_stamps_s: dict[str, FloatArray] = field(default_factory=dict)  # per output topic
    configured_rates_hz: dict[str, float] = field(default_factory=dict)  # per node
    wheel_cmd_max_radps: float | None = None
    velocity_ref: Reference | None = None
    accel_ref: Reference | None = None


def goal_timeline(events: Iterable[GoalEvent]) -> list[Goal]:
    """Every goal queued during the run, with its reach time, replaying the queue rules.

    Example:
        >>> events = [GoalEvent(0.0, "point", ((1.0, 0.0),)),
        ...           GoalEvent(0.1, "point", ((2.0, 0.0),)),
        ...           GoalEvent(5.0, "reached", ((1.0, 0.0),), stamp_s=5.0),
        ...           GoalEvent(6.0, "path", ((0.0, 3.0),))]
        >>> [(g.index, g.reached_s, g.cancelled) for g in goal_timeline(events)]
        [(1, 5.0, False), (2, None, True), (3, None, False)]
    """
    goals: list[Goal] = []
    queue: list[Goal] = []
    for event in sorted(events, key=lambda e: e.time_s):
        if event.kind == "point":
            for x, y in event.points:
                goal = Goal(len(goals) + 1, x, y, event.time_s)
                goals.append(goal)
                queue.append(goal)
        elif event.kind == "path":
            for goal in queue:
                goal.cancelled = True
            queue = []
            for x, y in event.points:
                goal = Goal(len(goals) + 1, x, y, event.time_s)
                goals.append(goal)
                queue.append(goal)
        elif event.kind == "reached" and queue:
            ((px, py),) = event.points
            match = next(
                (g for g in queue if math.hypot(g.x_m - px, g.y_m - py) < SAME_GOAL_M), queue[0]
            )
            queue.remove(match)
            match.reached_s = event.stamp_s
    return goals


def _stamp_s(header: Any) -> float:
    return int(header.stamp.sec) + int(header.stamp.nanosec) / 1e9


def _raw_stamp_s(data: bytes) -> float:
    """The header stamp of a CDR message whose first field is a std_msgs/Header (s)."""
    sec, nanosec = (_STAMP if data[1] == 1 else _STAMP_BE).unpack_from(data, 4)
    return sec + nanosec / 1e9


def _track(messages: list[tuple[float, Any]]) -> Track:
    """A world-frame track from (log time s, Odometry) pairs, sorted by stamp."""
    n = len(messages)
    t, x, y, yaw, vx, vy, log = (np.empty(n) for _ in range(7))
    qx, qy, qz, qw = (np.empty(n) for _ in range(4))
    body = np.zeros(n, dtype=bool)
    for i, (log_s, msg) in enumerate(messages):
        t[i], log[i] = _stamp_s(msg.header), log_s
        pose, twist = msg.pose.pose, msg.twist.twist
        x[i], y[i] = pose.position.x, pose.position.y
        qx[i], qy[i], qz[i], qw[i] = (pose.orientation.x, pose.orientation.y,
                                      pose.orientation.z, pose.orientation.w)
        vx[i], vy[i] = twist.linear.x, twist.linear.y
        body[i] = msg.child_frame_id not in (*WORLD_FRAMES, msg.header.frame_id)
    yaw = yaw_from_quaternion(qx, qy, qz, qw)
    # REP-103: an Odometry twist is in child_frame_id; rotate body-frame twists by yaw.
    c, s = np.cos(yaw), np.sin(yaw)
    vx, vy = np.where(body, c * vx - s * vy, vx), np.where(body, s * vx + c * vy, vy)
    order = np.argsort(t, kind="stable")
    return Track(t[order], x[order], y[order], yaw[order], vx[order], vy[order], log[order])


def _reference(messages: list[Any], attr: str, truth: Track) -> Reference | None:
    """World-frame (x, y) of the ``attr`` vector (``twist`` or ``accel``) of stamped messages."""
    if not messages:
        return None
    t = np.array([_stamp_s(m.header) for m in messages])
    x = np.array([getattr(m, attr).linear.x for m in messages])
    y = np.array([getattr(m, attr).linear.y for m in messages])
    body = np.array([m.header.frame_id not in WORLD_FRAMES for m in messages])
    if body.any() and len(truth.t_s):
        yaw = truth.yaw_rad[nearest_indices(truth.t_s, t)]
        c, s = np.cos(yaw), np.sin(yaw)
        x, y = np.where(body, c * x - s * y, x), np.where(body, s * x + c * y, y)
    return Reference(t, x, y)


def load_run(bag_dir: str | Path) -> RunData:
    """Read the topics the metrics need from a bag.

    Raises:
        NotABagError: not a readable bag.
        BagInputError: the bag has no /sim/ground_truth messages.
    """
    decoded_topics = [GROUND_TRUTH.name, OBSERVER_ODOM.name, GOAL_POINT.name, GOAL_PATH.name,
                      GOAL_REACHED.name, DIAGNOSTICS.name, WHEEL_CMD.name, VELOCITY_REF.name,
                      ACCEL_REF.name]
    by_topic: dict[str, list[tuple[float, Any]]] = {name: [] for name in decoded_topics}
    loop_topics = sorted(set(LOOP_OUTPUT_TOPICS.values()))
    stamps: dict[str, list[float]] = {name: [] for name in loop_topics}
    with BagReader(bag_dir) as bag:
        name = bag.name
        controller = bag.metadata().custom_data.get("controller", "")
        available = set(bag.topics())
        wanted = [t for t in decoded_topics if t in available]
        for item in bag.messages(wanted):
            by_topic[item.topic].append((item.log_time_ns / 1e9, item.message))
        for topic, _log_ns, data in bag.raw_messages([t for t in loop_topics if t in available]):
            stamps[topic].append(_raw_stamp_s(data))
    if not by_topic[GROUND_TRUTH.name]:
        raise BagInputError(f"{bag_dir}: no {GROUND_TRUTH.name} messages to analyse")
    truth = _track(by_topic[GROUND_TRUTH.name])
    observer = _track(by_topic[OBSERVER_ODOM.name]) if by_topic[OBSERVER_ODOM.name] else None

    by_log = np.argsort(truth.log_s, kind="stable")
    log_axis, stamp_axis = truth.log_s[by_log], truth.t_s[by_log]

    def to_stamp_clock(log_s: float) -> float:
        return float(np.interp(log_s, log_axis, stamp_axis))

    def sent_time(log_s: float, header: Any) -> float:
        # A goal stamped with sim time (the harness does) is taken at its stamp; a hand-
        # made goal (zero or wall-clock stamp) at its log time mapped to the stamp clock.
        stamp = _stamp_s(header)
        if stamp > 0.0 and truth.t_s.size and truth.t_s.min() <= stamp <= truth.t_s.max():
            return stamp
        return to_stamp_clock(log_s)

    events: list[GoalEvent] = []
    for log_s, msg in by_topic[GOAL_POINT.name]:
        events.append(GoalEvent(sent_time(log_s, msg.header), "point",
                                ((msg.point.x, msg.point.y),)))
    for log_s, msg in by_topic[GOAL_PATH.name]:
        points = tuple((p.pose.position.x, p.pose.position.y) for p in msg.poses)
        events.append(GoalEvent(sent_time(log_s, msg.header), "path", points))
    for log_s, msg in by_topic[GOAL_REACHED.name]:
        events.append(GoalEvent(to_stamp_clock(log_s), "reached", ((msg.point.x, msg.point.y),),
                                stamp_s=_stamp_s(msg.header)))
    rates: dict[str, float] = {}
    for _log_s, msg in by_topic[DIAGNOSTICS.name]:
        for status in msg.status:
            node = str(status.name).split(":")[0].strip().lstrip("/")
            for pair in status.values:
                if pair.key == "configured_rate_hz":
                    try:
                        rates[node] = float(pair.value)
                    except ValueError:
                        continue
    wheel_max = None
    speeds = [abs(v) for _log, m in by_topic[WHEEL_CMD.name] for v in m.velocity]
    if speeds:
        wheel_max = float(max(speeds))
    return RunData(
        name=name,
        controller=controller,
        truth=truth,
        observer=observer,
        events=events,
        loop_stamps_s={topic: np.array(values) for topic, values in stamps.items()},
        configured_rates_hz=rates,
        wheel_cmd_max_radps=wheel_max,
        velocity_ref=_reference([m for _, m in by_topic[VELOCITY_REF.name]], "twist", truth),
        accel_ref=_reference([m for _, m in by_topic[ACCEL_REF.name]], "accel", truth),
    )


# --------------------------------------------------------------------------- metrics


@dataclass(frozen=True)
class Segment:
    """The stretch of a run that belongs to one goal: times (s) and straight line (m)."""

    goal: Goal
    t0_s: float
    t1_s: float
    start_xy: tuple[float, float]


def segments(run: RunData, goals: Sequence[Goal]) -> list[Segment]:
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
        prev_t, prev_xy = goal.reached_s, (goal.x_m, goal.y_m)
    active = [g for g in goals if g.reached_s is None and not g.cancelled]
    if active:
        result.append(Segment(active[0], prev_t, float(truth.t_s[-1]), prev_xy))
    return result


def compute_metrics(run: RunData) -> dict[str, Any]:
    """The metrics of one run (see docs/recording.md for every key and unit)."""
    truth = run.truth
    goals = goal_timeline(run.events)
    segs = {s.goal.index: s for s in segments(run, goals)}
    t_start = min((g.sent_s for g in goals), default=float(truth.t_s[0]))
    i0 = int(nearest_indices(truth.t_s, np.array([t_start]))[0])
    yaw0 = float(truth.yaw_rad[i0])
    goal_rows: list[dict[str, Any]] = []
    all_dev: list[FloatArray] = []
    for goal in goals:
        row: dict[str, Any] = {
            "index": goal.index, "x_m": goal.x_m, "y_m": goal.y_m,
            "reached": goal.reached_s is not None, "cancelled": goal.cancelled,
            "sent_time_s": goal.sent_s, "reach_time_s": goal.reached_s,
            "time_s": None if goal.reached_s is None else goal.reached_s - t_start,
            "final_error_m": None, "max_deviation_m": None, "rms_deviation_m": None,
            "max_heading_deviation_rad": None, "samples": 0,
        }
        seg = segs.get(goal.index)
        if seg is not None:
            t_end = goal.reached_s if goal.reached_s is not None else float(truth.t_s[-1])
            k = int(nearest_indices(truth.t_s, np.array([t_end]))[0])
            row["final_error_m"] = math.hypot(truth.x_m[k] - goal.x_m, truth.y_m[k] - goal.y_m)
            mask = truth.window(seg.t0_s, seg.t1_s)
            dev = cross_track(truth.xy[mask], seg.start_xy, (goal.x_m, goal.y_m))
            heading = np.abs(wrap_angle(truth.yaw_rad[mask] - yaw0))
            all_dev.append(dev)
            row |= {"max_deviation_m": _max(dev), "rms_deviation_m": _rms(dev),
                    "max_heading_deviation_rad": _max(heading), "samples": int(mask.sum())}
        goal_rows.append(row)
    reached = [g for g in goals if g.reached_s is not None]
    deviations = np.concatenate(all_dev) if all_dev else np.empty(0)
    after_start = truth.t_s >= t_start
    t_acc, ax, ay = truth.acceleration()
    metrics: dict[str, Any] = {
        "bag": run.name,
        "controller": run.controller or None,
        "goal_count": len(goals),
        "reached_count": len(reached),
        "all_reached": bool(goals) and len(reached) == len([g for g in goals if not g.cancelled]),
        "start_time_s": t_start,
        "total_time_s": (
            max(float(g.reached_s or 0.0) for g in reached) - t_start if reached else None
        ),
        "duration_s": float(truth.t_s[-1] - truth.t_s[0]),
        "max_final_error_m": _max(np.array([r["final_error_m"] for r in goal_rows
                                            if r["reached"]])),
        "max_deviation_m": _max(deviations),
        "rms_deviation_m": _rms(deviations),
        "max_heading_deviation_rad": _max(
            np.abs(wrap_angle(truth.yaw_rad[after_start] - yaw0))
        ),
        "peak_speed_mps": _max(np.hypot(truth.vx_mps, truth.vy_mps)),
        "peak_acceleration_mps2": _max(np.hypot(ax, ay)) if len(t_acc) >= 3 else None,
        "max_wheel_cmd_radps": run.wheel_cmd_max_radps,
        "goals": goal_rows,
        "observer": observer_error(run),
        "loops": loop_timing(run),
    }
    return metrics


def observer_error(run: RunData) -> dict[str, Any] | None:
    """Observer minus ground truth at each observer sample (nearest truth sample in time).

    Returns ``samples``, ``x_rms_m``, ``x_max_m``, ``y_rms_m``, ``y_max_m``,
    ``position_rms_m``, ``yaw_rms_rad``, ``yaw_max_rad`` (max of absolute errors), or None
    without /observer/odom inside the ground-truth time span.
    """
    obs, truth = run.observer, run.truth
    if obs is None:
        return None
    inside = (obs.t_s >= truth.t_s[0]) & (obs.t_s <= truth.t_s[-1])
    if not inside.any():
        return None
    k = nearest_indices(truth.t_s, obs.t_s[inside])
    ex = obs.x_m[inside] - truth.x_m[k]
    ey = obs.y_m[inside] - truth.y_m[k]
    eyaw = wrap_angle(obs.yaw_rad[inside] - truth.yaw_rad[k])
    return {
        "samples": int(inside.sum()),
        "x_rms_m": _rms(ex), "x_max_m": _max(np.abs(ex)),
        "y_rms_m": _rms(ey), "y_max_m": _max(np.abs(ey)),
        "position_rms_m": _rms(np.hypot(ex, ey)),
        "yaw_rms_rad": _rms(eyaw), "yaw_max_rad": _max(np.abs(eyaw)),
    }


def observer_error_series(run: RunData) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(t, ex, ey, eyaw) of :func:`observer_error` as time series (s, m, m, rad)."""
    obs, truth = run.observer, run.truth
    if obs is None:
        return np.empty(0), np.empty(0), np.empty(0), np.empty(0)
    inside = (obs.t_s >= truth.t_s[0]) & (obs.t_s <= truth.t_s[-1])
    k = nearest_indices(truth.t_s, obs.t_s[inside])
    return (obs.t_s[inside], obs.x_m[inside] - truth.x_m[k], obs.y_m[inside] - truth.y_m[k],
            wrap_angle(obs.yaw_rad[inside] - truth.yaw_rad[k]))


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


def loop_timing(run: RunData) -> dict[str, dict[str, Any]]:
    """Per loop: output topic, configured rate (Hz) and :func:`period_statistics`."""
    result: dict[str, dict[str, Any]] = {}
    for node in reported_loops(run):
        topic = LOOP_OUTPUT_TOPICS[node]
        configured = run.configured_rates_hz.get(node)
        stats = period_statistics(run.loop_stamps_s.get(topic, np.empty(0)), configured)
        result[node] = {"output_topic": topic, "configured_rate_hz": configured, **stats}
    return result


# --------------------------------------------------------------------------- output


def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def format_metrics(metrics: dict[str, Any]) -> str:
    """A short human summary of :func:`compute_metrics` output."""

    def num(value: Any, unit: str, fmt: str = ".3f") -> str:
        return "n/a" if value is None else f"{value:{fmt}} {unit}"

    lines = [
        f"{metrics['bag']}: {metrics['reached_count']}/{metrics['goal_count']} goals reached, "
        f"total time {num(metrics['total_time_s'], 's', '.2f')}",
    ]
    for goal in metrics["goals"]:
        state = "reached" if goal["reached"] else ("cancelled" if goal["cancelled"] else "NOT")
        lines.append(
            f"  goal {goal['index']} ({goal['x_m']:.2f}, {goal['y_m']:.2f}) {state}: "
            f"t {num(goal['time_s'], 's', '.2f')}, final error {num(goal['final_error_m'], 'm')}"
            f", max dev {num(goal['max_deviation_m'], 'm')}"
        )
    lines.append(
        f"  peak speed {num(metrics['peak_speed_mps'], 'm/s')}, "
        f"peak accel {num(metrics['peak_acceleration_mps2'], 'm/s^2')}"
    )
    obs = metrics["observer"]
    if obs is not None:
        lines.append(f"  observer RMS position error {num(obs['position_rms_m'], 'm', '.4f')}, "
                     f"yaw {num(obs['yaw_rms_rad'], 'rad', '.4f')}")
    for node, loop in metrics["loops"].items():
        lines.append(
            f"  {node}: configured {num(loop['configured_rate_hz'], 'Hz', 'g')}, achieved "
            f"{num(loop['achieved_rate_hz'], 'Hz', '.2f')}, "
            f"jitter p99 {num(loop['jitter_p99_ms'], 'ms', '.3f')}"
        )
    return "\n".join(lines)


def analyze(bag_dir: str | Path) -> dict[str, Any]:
    """Compute a bag's metrics; write ``metrics.json`` and ``figures/*.png`` into it.

    Args:
        bag_dir: a bag directory (a bare ``.mcap`` file: outputs go next to it).

    Returns:
        The metrics, as written to metrics.json.

    Raises:
        NotABagError: not a readable bag (an unfinished one needs ``recover`` first).
        BagInputError: no ground truth in the bag.
    """
    from omni_humanoid_tools.analysis.figures import write_figures

    path = Path(bag_dir)
    out_dir = path if path.is_dir() else path.parent
    run = load_run(path)
    metrics = _json_ready(compute_metrics(run))
    (out_dir / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    write_figures(run, metrics, out_dir / FIGURES_DIR)
    return metrics
