"""The data of a recorded run, decoded from the bag alone (numpy; no ROS graph, no rclpy).

:func:`load_run` reads the topics the metrics and figures need into a :class:`RunData`:
tracks of ground truth and observer, the goal messages as :class:`GoalEvent`, the loops'
output stamps, their configured rates (from /diagnostics), and the cascade references;
and, from the run directory around the bag, the per-axis limits the controller ran with
(:func:`run_limits`: the harness's ``params.yaml`` record, else config/cascade.yaml).

Clocks: every time is on the header-stamp clock (sim time in a simulated run), in seconds.
A goal message's send time is its log time mapped onto that clock through the ground-truth
messages (their log time against their stamp), so the metrics do not depend on whether the
recorder ran on sim time or on the system clock.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.kinematics import rotate_planar, yaw_from_quaternion
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.robot_config import default_robot_config_path
from omni_humanoid_ros.conversions import stamp_to_s
from omni_humanoid_ros.topics import (
    ACCEL_REF,
    DIAGNOSTICS,
    GOAL_PATH,
    GOAL_POINT,
    GOAL_REACHED,
    GROUND_TRUTH,
    LOOP_OUTPUT_TOPICS,
    OBSERVER_ODOM,
    REFERENCE,
    VELOCITY_REF,
    WHEEL_CMD,
)
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.errors import BagInputError, NotABagError

#: Frames in which a twist or acceleration is already expressed in the world frame.
WORLD_FRAMES = ("", "odom", "map", "world")
#: The run directory's record of every node's parameters (written by ``omni-humanoid run``).
RUN_PARAMS_FILE = "params.yaml"
#: The shipped parameter file whose ``/**`` block holds the default limits.
DEFAULT_LIMITS_FILE = "cascade.yaml"
#: The nodes whose max_velocity and max_acceleration limit each controller's motion.
LIMIT_NODES = {"cascade": ("position_loop", "velocity_loop", "acceleration_loop"),
               "pid": ("pid_baseline",)}
_STAMP = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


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
    reference_pose: Reference | None = None  # /cascade/reference's (x, y) (_trajectory)
    reference_accel: Reference | None = None  # and its acceleration
    limits: AxisLimits | None = None  # per-axis limits the controller ran with
    limits_source: str | None = None  # where they come from (see run_limits)
    scenario: str = ""  # custom_data.scenario: the scenario's name, if recorded


def node_parameters(params_file: Any, node: str) -> dict[str, Any]:
    """A node's parameters in a parsed ROS 2 parameter file: the ``/**`` block, then its own.

    Example:
        >>> node_parameters({"/**": {"ros__parameters": {"a": 1, "b": 2}},
        ...                  "n": {"ros__parameters": {"b": 3}}}, "n")
        {'a': 1, 'b': 3}
    """
    params: dict[str, Any] = {}
    if isinstance(params_file, dict):
        for key in ("/**", node):
            block = params_file.get(key)
            values = block.get("ros__parameters") if isinstance(block, dict) else None
            if isinstance(values, dict):
                params.update(values)
    return params


def limits_of_nodes(params_file: Any, nodes: Sequence[str]) -> AxisLimits | None:
    """Per axis, the smallest max_velocity and max_acceleration that ``nodes`` are given.

    Nodes that set neither are left out; None when none sets both, or a value is malformed
    (the nodes would have refused it).

    Example:
        >>> data = {"/**": {"ros__parameters": {"max_velocity": [0.4, 0.4, 1.0],
        ...                                     "max_acceleration": [0.8, 0.8, 2.0]}},
        ...         "b": {"ros__parameters": {"max_acceleration": [0.5, 0.9, 2.0]}}}
        >>> limits_of_nodes(data, ["a", "b"]).max_acceleration
        (0.5, 0.8, 2.0)
    """
    velocity: list[FloatArray] = []
    acceleration: list[FloatArray] = []
    for node in nodes:
        params = node_parameters(params_file, node)
        if "max_velocity" in params and "max_acceleration" in params:
            try:
                v = np.asarray(params["max_velocity"], dtype=float).reshape(3)
                a = np.asarray(params["max_acceleration"], dtype=float).reshape(3)
            except (TypeError, ValueError):
                return None
            velocity.append(v)
            acceleration.append(a)
    if not velocity:
        return None
    v, a = np.min(velocity, axis=0), np.min(acceleration, axis=0)
    try:
        return AxisLimits((float(v[0]), float(v[1]), float(v[2])),
                          (float(a[0]), float(a[1]), float(a[2])))
    except ValueError:
        return None


def _read_params_file(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return None


def run_limits(run_dir: str | Path, controller: str) -> tuple[AxisLimits | None, str | None]:
    """The per-axis limits a run's controller used, and where they come from.

    The run directory's ``params.yaml`` (every node's parameters as ``omni-humanoid run``
    gave them) if it sets them for the controller's nodes (:data:`LIMIT_NODES`; the
    cascade's three loops, smallest per axis; any of them for an unknown controller);
    else the ``/**`` defaults of the shipped config/cascade.yaml. Returns (limits,
    ``"params.yaml"`` or ``"config/cascade.yaml"``), or (None, None) if neither has them.
    """
    nodes = LIMIT_NODES.get(controller) or tuple(n for ns in LIMIT_NODES.values() for n in ns)
    recorded = Path(run_dir) / RUN_PARAMS_FILE
    if recorded.is_file():
        limits = limits_of_nodes(_read_params_file(recorded), nodes)
        if limits is not None:
            return limits, RUN_PARAMS_FILE
    shipped = default_robot_config_path().parent / DEFAULT_LIMITS_FILE
    limits = limits_of_nodes(_read_params_file(shipped), nodes)
    return (limits, f"config/{DEFAULT_LIMITS_FILE}") if limits is not None else (None, None)



def _rawstamp_to_s(data: bytes) -> float:
    """The header stamp of a CDR message whose first field is a std_msgs/Header (s).

    Raises:
        ValueError: ``data`` is too short to hold the stamp.
    """
    if len(data) < 4 + _STAMP.size:
        raise ValueError(f"a message of {len(data)} bytes holds no header stamp")
    sec, nanosec = (_STAMP if data[1] == 1 else _STAMP_BE).unpack_from(data, 4)
    return sec + nanosec / 1e9


def _track(messages: list[tuple[float, Any]]) -> Track:
    """A world-frame track from (log time s, Odometry) pairs, sorted by stamp."""
    n = len(messages)
    t, x, y, yaw, vx, vy, log = (np.empty(n) for _ in range(7))
    qx, qy, qz, qw = (np.empty(n) for _ in range(4))
    body = np.zeros(n, dtype=bool)
    for i, (log_s, msg) in enumerate(messages):
        t[i], log[i] = stamp_to_s(msg.header.stamp), log_s
        pose, twist = msg.pose.pose, msg.twist.twist
        x[i], y[i] = pose.position.x, pose.position.y
        qx[i], qy[i], qz[i], qw[i] = (pose.orientation.x, pose.orientation.y,
                                      pose.orientation.z, pose.orientation.w)
        vx[i], vy[i] = twist.linear.x, twist.linear.y
        body[i] = msg.child_frame_id not in (*WORLD_FRAMES, msg.header.frame_id)
    yaw = yaw_from_quaternion(qx, qy, qz, qw)
    # REP-103: an Odometry twist is in child_frame_id; rotate body-frame twists by yaw.
    wx, wy = rotate_planar(vx, vy, yaw)
    vx, vy = np.where(body, wx, vx), np.where(body, wy, vy)
    order = np.argsort(t, kind="stable")
    return Track(t[order], x[order], y[order], yaw[order], vx[order], vy[order], log[order])


def _reference(messages: list[Any], attr: str, truth: Track) -> Reference | None:
    """World-frame (x, y) of the ``attr`` vector (``twist`` or ``accel``) of stamped messages."""
    if not messages:
        return None
    t = np.array([stamp_to_s(m.header.stamp) for m in messages])
    x = np.array([getattr(m, attr).linear.x for m in messages])
    y = np.array([getattr(m, attr).linear.y for m in messages])
    body = np.array([m.header.frame_id not in WORLD_FRAMES for m in messages])
    if body.any() and len(truth.t_s):
        wx, wy = rotate_planar(x, y, truth.yaw_rad[nearest_indices(truth.t_s, t)])
        x, y = np.where(body, wx, x), np.where(body, wy, y)
    return Reference(t, x, y)


def _trajectory(messages: list[Any], kind: str) -> Reference | None:
    """The (x, y) pose or acceleration of /cascade/reference, in ``odom``, at every point:
    each message's points (its stamp plus ``time_from_start``) up to the next message's
    stamp, so a position loop that publishes one period ahead at 10 Hz gives the
    reference on the velocity loop's 20 ms grid."""
    if not messages:
        return None
    ordered = sorted(messages, key=lambda m: stamp_to_s(m.header.stamp))
    stamps = [stamp_to_s(m.header.stamp) for m in ordered]
    t, x, y = [], [], []
    for msg, stamp, until in zip(ordered, stamps, [*stamps[1:], math.inf], strict=True):
        for point in msg.points:
            when = stamp + point.time_from_start.sec + point.time_from_start.nanosec / 1e9
            if when >= until and when > stamp:
                break
            vector = (point.transforms[0].translation if kind == "pose"
                      else point.accelerations[0].linear)
            t.append(when)
            x.append(vector.x)
            y.append(vector.y)
    return Reference(np.array(t), np.array(x), np.array(y))


def load_run(bag_dir: str | Path) -> RunData:
    """Read the topics the metrics need from a bag.

    Raises:
        NotABagError: not a readable bag.
        BagInputError: the bag has no /sim/ground_truth messages.
    """
    decoded_topics = [GROUND_TRUTH.name, OBSERVER_ODOM.name, GOAL_POINT.name, GOAL_PATH.name,
                      GOAL_REACHED.name, DIAGNOSTICS.name, WHEEL_CMD.name, VELOCITY_REF.name,
                      ACCEL_REF.name, REFERENCE.name]
    by_topic: dict[str, list[tuple[float, Any]]] = {name: [] for name in decoded_topics}
    loop_topics = sorted(set(LOOP_OUTPUT_TOPICS.values()))
    stamps: dict[str, list[float]] = {name: [] for name in loop_topics}
    with BagReader(bag_dir) as bag:
        name = bag.name
        custom = bag.metadata().custom_data
        controller, scenario = custom.get("controller", ""), custom.get("scenario", "")
        available = set(bag.topics())
        wanted = [t for t in decoded_topics if t in available]
        for item in bag.messages(wanted):
            by_topic[item.topic].append((item.log_time_ns / 1e9, item.message))
        for topic, _log_ns, data in bag.raw_messages([t for t in loop_topics if t in available]):
            try:
                stamps[topic].append(_rawstamp_to_s(data))
            except ValueError as exc:
                raise NotABagError(f"{bag_dir}: {topic}: {exc}") from None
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
        stamp = stamp_to_s(header.stamp)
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
                                stamp_s=stamp_to_s(msg.header.stamp)))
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
    path = Path(bag_dir)
    limits, limits_source = run_limits(path if path.is_dir() else path.parent, controller)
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
        reference_pose=_trajectory([m for _, m in by_topic[REFERENCE.name]], "pose"),
        reference_accel=_trajectory([m for _, m in by_topic[REFERENCE.name]], "accel"),
        limits=limits,
        limits_source=limits_source,
        scenario=scenario,
    )
