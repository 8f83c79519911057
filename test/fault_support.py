"""Test support for test_faults.py: a running cascade stack and a probe that injects faults.

The probe is a :class:`~omni_humanoid_ros.runtime.LeanNode` that polls its subscriptions
and decodes the 250 Hz topics from raw CDR, so that watching the stack costs little CPU
(an rclpy executor would take about half a core at these rates, on a two-core machine).
It records ground truth, the observer's odometry, the wheel commands, the joint states
and the latest /diagnostics of every node, and publishes whatever a fault needs: bad
wheel commands, sensor samples, /clock messages, goals.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from omni_humanoid_core.ticks import NS_PER_S
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.runtime import LeanNode, NodeRuntime

WHEELS = ("wheel_fl", "wheel_rl", "wheel_rr", "wheel_fr")  # config/robot.yaml


@dataclass(frozen=True)
class TruthSample:
    t: float
    xy: np.ndarray
    speed: float
    yaw: float


def _yaw(pose: tuple[float, ...]) -> float:
    qx, qy, qz, qw = pose[3:]
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class FaultProbe(LeanNode):
    """Watches the stack and injects faults (module docstring)."""

    def __init__(self, context: rclpy.Context) -> None:
        super().__init__("fault_probe", context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=False)])
        self.truth: list[TruthSample] = []
        self.odom: list[tuple[float, np.ndarray, float]] = []  # (t, xy, yaw)
        self.wheel_cmds: list[tuple[float, np.ndarray]] = []
        self.wheel_rates: list[tuple[float, np.ndarray]] = []
        self.accel_ref_stamps: list[float] = []
        self.reached: list[tuple[float, float]] = []
        self.diagnostics: dict[str, tuple[int, str, dict[str, str]]] = {}
        self.subscribe(topics.GROUND_TRUTH, self._on_truth, polled=True, raw=True)
        self.subscribe(topics.OBSERVER_ODOM, self._on_odom, polled=True, raw=True)
        self.subscribe(topics.WHEEL_CMD, self._on_wheel_cmd, polled=True, raw=True)
        self.subscribe(topics.SIM_JOINT_STATES, self._on_joints, polled=True, raw=True)
        self.subscribe(topics.ACCEL_REF, self._on_accel_ref, polled=True, raw=True)
        #: The newest stamp (ns) seen on each raw sensor topic.
        self.sensor_stamp_ns = {topics.ENCODERS.name: 0, topics.IMU.name: 0}
        #: The last 4 s (at 250 Hz) of each raw sensor topic, (stamp ns, bytes), to replay.
        self.sensor_raw: dict[str, deque[tuple[int, bytes]]] = {
            name: deque(maxlen=1000) for name in self.sensor_stamp_ns}
        self._own: set[bytes] = set()
        for topic in (topics.ENCODERS, topics.IMU):
            self.subscribe(topic, lambda data, name=topic.name: self._on_sensor(name, data),
                           polled=True, raw=True)
        self.subscribe(topics.GOAL_REACHED, self._on_reached, polled=True)
        self.subscribe(topics.DIAGNOSTICS, self._on_diagnostics, polled=True)
        self.pubs = {t.name: self.publisher(t) for t in (
            topics.WHEEL_CMD, topics.ENCODERS, topics.IMU, topics.CLOCK, topics.GOAL_POINT,
            topics.GOAL_PATH, topics.ARM_TARGET)}

    # -- recording --------------------------------------------------------------------
    def _on_truth(self, data: bytes) -> None:
        odom = cdr.decode_odometry(data)
        self.truth.append(TruthSample(odom.stamp_ns / NS_PER_S, np.array(odom.pose[:2]),
                                      math.hypot(*odom.twist[:2]), _yaw(odom.pose)))

    def _on_odom(self, data: bytes) -> None:
        odom = cdr.decode_odometry(data)
        self.odom.append((odom.stamp_ns / NS_PER_S, np.array(odom.pose[:2]), _yaw(odom.pose)))

    def _on_wheel_cmd(self, data: bytes) -> None:
        msg = cdr.decode_joint_state(data)
        self.wheel_cmds.append((msg.stamp_ns / NS_PER_S, np.array(msg.velocity)))

    def _on_joints(self, data: bytes) -> None:
        msg = cdr.decode_joint_state(data)
        index = [msg.name.index(w) for w in WHEELS]
        self.wheel_rates.append((msg.stamp_ns / NS_PER_S, np.array(msg.velocity)[index]))

    def _on_sensor(self, name: str, data: bytes) -> None:
        if bytes(data) in self._own:  # its own injections are not the sensors'
            return
        stamp = cdr.header_stamp_ns(data)
        self.sensor_stamp_ns[name] = max(self.sensor_stamp_ns[name], stamp)
        self.sensor_raw[name].append((stamp, bytes(data)))

    def _on_accel_ref(self, data: bytes) -> None:
        self.accel_ref_stamps.append(cdr.decode_vector6(data).stamp_ns / NS_PER_S)

    def _on_reached(self, msg: PointStamped) -> None:
        self.reached.append((msg.point.x, msg.point.y))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = (
                status.level[0], status.message, {kv.key: kv.value for kv in status.values})

    # -- injecting --------------------------------------------------------------------
    def publish_raw(self, topic: str, data: bytes) -> None:
        if topic in self.sensor_raw:
            self._own.add(bytes(data))
        self.pubs[topic].publish(data)

    def send_wheels(self, rates: Sequence[float], stamp_ns: int,
                    names: Sequence[str] = WHEELS) -> None:
        self.publish_raw(topics.WHEEL_CMD.name, cdr.encode_joint_state(cdr.JointStateData(
            stamp_ns, tuple(names), (), tuple(float(r) for r in rates))))

    def send_goal(self, x: float, y: float, frame: str = "odom") -> None:
        msg = PointStamped()
        msg.header.frame_id = frame
        msg.point.x, msg.point.y = x, y
        self.pubs[topics.GOAL_POINT.name].publish(msg)

    def send_path(self, points: Sequence[tuple[float, float]]) -> None:
        path = PathMsg()
        path.header.frame_id = "odom"
        for x, y in points:
            pose = PoseStamped()
            pose.header.frame_id = "odom"
            pose.pose.position.x, pose.pose.position.y = x, y
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        self.pubs[topics.GOAL_PATH.name].publish(path)


class Watch:
    """The probe in its own context and runtime, with waiting helpers."""

    def __init__(self, domain_id: int) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.probe = FaultProbe(self.context)
        self.runtime = NodeRuntime(self.probe)

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
            self.runtime.spin_once(0.02)

    def spin_wall(self, seconds: float) -> None:
        """Take what arrives for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.runtime.spin_once(max(0.0, end - time.monotonic()))

    def sim_time(self) -> float:
        truth = self.probe.truth
        return truth[-1].t if truth else 0.0

    def spin_sim(self, seconds: float, tick: Callable[[], None] = lambda: None) -> None:
        """Run for ``seconds`` of sim time, calling ``tick`` at every wake."""
        end = self.sim_time() + seconds

        def done() -> bool:
            tick()
            return self.sim_time() >= end

        self.wait_until(done, 60.0 + 5 * seconds, f"{seconds} s of sim time")

    def truth_since(self, t0: float) -> list[TruthSample]:
        return [s for s in self.probe.truth if s.t >= t0]

    def position(self) -> np.ndarray:
        return self.probe.truth[-1].xy.copy()

    def _newest_estimate_and_truth(self) -> tuple[np.ndarray, float, TruthSample]:
        t, xy, yaw = self.probe.odom[-1]
        return xy, yaw, min(self.probe.truth[-300:], key=lambda s: abs(s.t - t))

    def estimate_error(self) -> float:
        """|estimated - true| position (m) at the newest odometry stamp."""
        xy, _, truth = self._newest_estimate_and_truth()
        return float(np.linalg.norm(xy - truth.xy))

    def yaw_estimate_error(self) -> float:
        """Estimated - true yaw (rad, wrapped, signed) at the newest odometry stamp."""
        _, yaw, truth = self._newest_estimate_and_truth()
        return math.remainder(yaw - truth.yaw, math.tau)

    def diagnostic(self, name: str, newer_than_s: float = 0.0) -> tuple[int, str, dict[str, str]]:
        """The next /diagnostics status of ``name`` received after now + ``newer_than_s``."""
        self.probe.diagnostics.pop(name, None)
        self.wait_until(lambda: name in self.probe.diagnostics, 10.0, f"{name} diagnostics")
        if newer_than_s > 0.0:
            end = time.monotonic() + newer_than_s
            self.wait_until(lambda: time.monotonic() > end, newer_than_s + 1.0, "a while")
            return self.diagnostic(name)
        return self.probe.diagnostics[name]

    def reset_encoders(self) -> None:
        """Call the encoders' ~/reset_counters (a client needs an executor: a node of its
        own for the call)."""
        node = Node("fault_probe_client", context=self.context)
        try:
            client = node.create_client(Trigger, "/encoders/reset_counters")
            assert client.wait_for_service(timeout_sec=10.0), "no reset_counters service"
            executor = SingleThreadedExecutor(context=self.context)
            executor.add_node(node)
            future = client.call_async(Trigger.Request())
            executor.spin_until_future_complete(future, timeout_sec=10.0)
            result = future.result()
            assert result is not None and result.success, result
            executor.shutdown()
        finally:
            node.destroy_node()

    def close(self) -> None:
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.context)


def stamp_ns(watch: Watch, offset_s: float = 0.0) -> int:
    """A stamp at the latest sim time seen, plus ``offset_s``."""
    return round((watch.sim_time() + offset_s) * NS_PER_S)


def log_text(log_dir: Path, node: str) -> str:
    return (log_dir / f"{node}.log").read_text(errors="replace")
