"""Synthetic run bags with known answers, written with the package's BagWriter.

The robot starts at (0, 0) and drives two 10 s straight segments, (0,0) -> G1 = (1,0) and
G1 -> G2 = (1,1), with the smooth progress ``s(tau) = (1 - cos(pi tau)) / 2`` and a lateral
bump ``A sin^2(pi tau)`` (so the cross-track deviation of segment k peaks at exactly
``|A_k|`` at mid-segment). /goal_reached fires at tau = 0.95 and 0.96 of each segment, when the
robot is still a known distance short. Yaw is ``0.04 sin(pi (t - 1) / 10)``; the twist is in
``base_link``. The observer is ground truth plus known offsets. Loop outputs have known
rates and jitter; /diagnostics reports the configured rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.topics import ALL_TOPICS, message_class
from omni_humanoid_tools.bag.metadata import qos_profiles_yaml
from omni_humanoid_tools.bag.recorder_qos import qos_spec
from omni_humanoid_tools.bag.writer import BagWriter

DT_S = 0.01  # ground truth period
T_SEG_S = 10.0
START_S = 1.0  # first goal sent; segment 1 starts
REACH_TAU = (0.95, 0.96)
GOALS = ((1.0, 0.0), (1.0, 1.0))
CANCELLED_GOAL = (-2.0, 3.0)
YAW_AMPLITUDE_RAD = 0.04
OBSERVER_DX_M = 0.002
OBSERVER_DY_M = 0.003  # alternating sign
OBSERVER_DYAW_RAD = (0.01, -0.02)  # first half, second half
WHEEL_MAX_RADPS = 7.5
#: (configured rate Hz, actual period s, alternating stamp jitter s) per loop.
LOOPS = {
    "position_loop": (20.0, 0.05, 0.0005),
    "velocity_loop": (50.0, 0.02, 0.0),
    "acceleration_loop": (100.0, 0.0102, 0.0),
}
END_S = 22.0


@dataclass(frozen=True)
class Design:
    """The known answers of a synthetic bag."""

    lateral: tuple[float, float]  # bump amplitude of each segment (m)
    reach_s: tuple[float, float]
    t_s: np.ndarray  # ground-truth stamps, as the analysis reads them back (s)


def stamp_seconds(ns: int) -> float:
    """Seconds of a stamp in ns, as ``sec + nanosec / 1e9`` (the analysis' rounding)."""
    return ns // 1_000_000_000 + (ns % 1_000_000_000) / 1e9


def _progress(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, ds/dtau, d2s/dtau2 of the smooth progress."""
    return (1 - np.cos(np.pi * tau)) / 2, np.pi / 2 * np.sin(np.pi * tau), \
        np.pi**2 / 2 * np.cos(np.pi * tau)


def _bump(tau: np.ndarray, amp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sin^2(pi tau) and its first two tau-derivatives."""
    return (amp * np.sin(np.pi * tau) ** 2, amp * np.pi * np.sin(2 * np.pi * tau),
            2 * amp * np.pi**2 * np.cos(2 * np.pi * tau))


def kinematics(t: np.ndarray, lateral: tuple[float, float]) -> dict[str, np.ndarray]:
    """World-frame position (m), velocity (m/s), acceleration (m/s^2) and yaw at times t."""
    out = {k: np.zeros_like(t) for k in ("x", "y", "vx", "vy", "ax", "ay")}
    seg1 = (t >= START_S) & (t <= START_S + T_SEG_S)
    seg2 = (t > START_S + T_SEG_S) & (t <= START_S + 2 * T_SEG_S)
    after = t > START_S + 2 * T_SEG_S
    tau1 = (t[seg1] - START_S) / T_SEG_S
    s, ds, dds = _progress(tau1)
    b, db, ddb = _bump(tau1, lateral[0])
    out["x"][seg1], out["vx"][seg1], out["ax"][seg1] = s, ds / T_SEG_S, dds / T_SEG_S**2
    out["y"][seg1], out["vy"][seg1], out["ay"][seg1] = b, db / T_SEG_S, ddb / T_SEG_S**2
    tau2 = (t[seg2] - START_S - T_SEG_S) / T_SEG_S
    s, ds, dds = _progress(tau2)
    b, db, ddb = _bump(tau2, lateral[1])
    out["x"][seg2], out["vx"][seg2], out["ax"][seg2] = 1 + b, db / T_SEG_S, ddb / T_SEG_S**2
    out["y"][seg2], out["vy"][seg2], out["ay"][seg2] = s, ds / T_SEG_S, dds / T_SEG_S**2
    out["x"][after], out["y"][after] = 1.0, 1.0
    out["yaw"] = np.where(
        (t >= START_S), YAW_AMPLITUDE_RAD * np.sin(np.pi * (t - START_S) / T_SEG_S), 0.0
    )
    return out


def _stamped(msg: object, ns: int, frame: str = "odom") -> object:
    header = msg.header  # type: ignore[attr-defined]
    header.stamp.sec, header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    header.frame_id = frame
    return msg


def _odometry(ns: int, x: float, y: float, yaw: float, vx_body: float, vy_body: float) -> object:
    msg = _stamped(message_class("nav_msgs/msg/Odometry")(), ns)
    msg.child_frame_id = "base_link"  # type: ignore[attr-defined]
    pose = msg.pose.pose  # type: ignore[attr-defined]
    pose.position.x, pose.position.y = x, y
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    twist = msg.twist.twist  # type: ignore[attr-defined]
    twist.linear.x, twist.linear.y = vx_body, vy_body
    return msg


def write_synthetic_bag(
    bag_dir: Path, *, controller: str, lateral: tuple[float, float] = (0.02, -0.03),
    use_path: bool = False, max_bag_duration_s: float = 0.0,
    drop_truth_s: tuple[float, float] | None = None,
) -> Design:
    """Write the synthetic run to ``bag_dir`` and return its design.

    With ``use_path`` the goals come as one /goal_path that replaces a queued /goal_point
    (which therefore counts as a cancelled goal), else as two /goal_point messages. With
    ``max_bag_duration_s`` the bag is split into files of that much log time. With
    ``drop_truth_s`` the ground-truth samples stamped in that (start, end) interval are
    left out, as a recorder that lost them would.
    """
    ns_grid = [round(k * DT_S * 1e9) for k in range(round(END_S / DT_S) + 1)]
    t = np.array([stamp_seconds(ns) for ns in ns_grid])
    kin = kinematics(t, lateral)
    reach_s = tuple(START_S + k * T_SEG_S + tau * T_SEG_S for k, tau in enumerate(REACH_TAU))
    messages: list[tuple[int, str, object]] = []  # (log ns, topic, message)

    c, s = np.cos(kin["yaw"]), np.sin(kin["yaw"])
    vx_body, vy_body = c * kin["vx"] + s * kin["vy"], -s * kin["vx"] + c * kin["vy"]
    half = len(t) // 2
    for i, ns in enumerate(ns_grid):
        if drop_truth_s is None or not drop_truth_s[0] < t[i] < drop_truth_s[1]:
            messages.append((ns, "/sim/ground_truth", _odometry(
                ns, kin["x"][i], kin["y"][i], kin["yaw"][i], vx_body[i], vy_body[i])))
        if i % 2 == 0:
            dyaw = OBSERVER_DYAW_RAD[0] if i < half else OBSERVER_DYAW_RAD[1]
            dy = OBSERVER_DY_M if (i // 2) % 2 == 0 else -OBSERVER_DY_M
            messages.append((ns, "/observer/odom", _odometry(
                ns, kin["x"][i] + OBSERVER_DX_M, kin["y"][i] + dy, kin["yaw"][i] + dyaw,
                vx_body[i], vy_body[i])))

    point_cls = message_class("geometry_msgs/msg/PointStamped")
    start_ns = round(START_S * 1e9)
    if use_path:
        cancelled = point_cls()
        cancelled.point.x, cancelled.point.y = CANCELLED_GOAL
        messages.append((start_ns - 500_000, "/goal_point", _stamped(cancelled, 0)))
        path = message_class("nav_msgs/msg/Path")()
        pose_cls = message_class("geometry_msgs/msg/PoseStamped")
        for x, y in GOALS:
            pose = pose_cls()
            pose.pose.position.x, pose.pose.position.y = x, y
            path.poses.append(pose)
        messages.append((start_ns, "/goal_path", _stamped(path, 0)))
    else:
        for k, (x, y) in enumerate(GOALS):
            goal = point_cls()
            goal.point.x, goal.point.y = x, y
            messages.append((start_ns + k * 1_000_000, "/goal_point", _stamped(goal, 0)))
    for (x, y), reach in zip(GOALS, reach_s, strict=True):
        reached = point_cls()
        reached.point.x, reached.point.y = x, y
        ns = round(reach * 1e9)
        messages.append((ns, "/goal_reached", _stamped(reached, ns)))

    loop_topics = {"position_loop": ("/cascade/wheel_rate_ref", "sensor_msgs/msg/JointState"),
                   "velocity_loop": ("/cascade/accel_ref", "geometry_msgs/msg/AccelStamped"),
                   "acceleration_loop": ("/cascade/accel_cmd", "geometry_msgs/msg/AccelStamped")}
    for node, (_rate, period, jitter) in LOOPS.items():
        topic, type_name = loop_topics[node]
        count = int(END_S / period)
        if count % 2 == 0:
            count -= 1  # odd: first and last stamps carry the same jitter
        for k in range(count):
            ns = round((k * period + (jitter if k % 2 else -jitter) + 2 * jitter) * 1e9)
            msg = _stamped(message_class(type_name)(), ns)
            if node == "velocity_loop":
                ti = np.array([stamp_seconds(ns)])
                ref = kinematics(ti, lateral)
                msg.accel.linear.x, msg.accel.linear.y = ref["ax"][0], ref["ay"][0]  # type: ignore[attr-defined]
            messages.append((ns, topic, msg))
    twist_cls = message_class("geometry_msgs/msg/TwistStamped")
    wheel_cls = message_class("sensor_msgs/msg/JointState")
    for k in range(int(END_S / 0.05)):
        ns = round(k * 0.05e9)
        ref = kinematics(np.array([stamp_seconds(ns)]), lateral)
        twist = _stamped(twist_cls(), ns)
        twist.twist.linear.x, twist.twist.linear.y = ref["vx"][0], ref["vy"][0]  # type: ignore[attr-defined]
        messages.append((ns, "/cascade/velocity_ref", twist))
        wheels = _stamped(wheel_cls(), ns)
        scale = WHEEL_MAX_RADPS if k == 200 else 1.0
        wheels.name = ["fl", "fr", "rl", "rr"]  # type: ignore[attr-defined]
        wheels.velocity = [scale, -scale / 2, 0.5, -1.0]  # type: ignore[attr-defined]
        messages.append((ns, "/wheel_cmd", wheels))
    diag_cls = message_class("diagnostic_msgs/msg/DiagnosticArray")
    status_cls = message_class("diagnostic_msgs/msg/DiagnosticStatus")
    pair_cls = message_class("diagnostic_msgs/msg/KeyValue")
    for second in range(int(END_S)):
        ns = second * 1_000_000_000
        diag = _stamped(diag_cls(), ns)
        diag.status = [  # type: ignore[attr-defined]
            status_cls(name=node, values=[pair_cls(key="configured_rate_hz", value=f"{rate:g}")])
            for node, (rate, _p, _j) in LOOPS.items()
        ]
        messages.append((ns, "/diagnostics", diag))

    table = {topic.name: topic for topic in ALL_TOPICS}
    with BagWriter(bag_dir, custom_data={"controller": controller},
                   max_bag_duration_s=max_bag_duration_s) as bag:
        for name in sorted({topic for _ns, topic, _m in messages}):
            topic = table[name]
            bag.add_topic(name, topic.type, qos_profiles_yaml([qos_spec(profile_for(topic.qos))]))
        for ns, topic, msg in sorted(messages, key=lambda item: item[0]):
            bag.write(topic, serialize_message(msg), ns)
    return Design(lateral, reach_s, t)  # type: ignore[arg-type]
