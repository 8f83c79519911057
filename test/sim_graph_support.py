"""Test support: start sim nodes as processes on an isolated ROS domain, and a probe node.

Every process gets its own ROS_DOMAIN_ID (:func:`domain_id`) and localhost-only
discovery; the probe runs in its own rclpy Context on the same domain, with sim time.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import ns_to_stamp, stamp_to_s
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_tools.harness.run import fresh_domain_id

#: Subscription queue depth of the probe's recorders.
RECORD_DEPTH = 1000


def domain_id() -> int:
    """A ROS_DOMAIN_ID no other run or test stack on this machine has: the harness's own
    allocator (``run.fresh_domain_id``), held by this test process until it exits. (Ids
    derived from the pid overlapped between modules and between two suites run at once:
    a second graph on the domain answered a golden route's goals.)"""
    return fresh_domain_id()


class NodeProcesses:
    """Node processes started with ``python -m module --ros-args -p ...``."""

    def __init__(self, domain: int, log_dir: Path) -> None:
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, module: str, params: dict[str, Any]) -> None:
        args = [sys.executable, "-m", module, "--ros-args"]
        for key, value in params.items():
            args += ["-p", f"{key}:={str(value).lower() if isinstance(value, bool) else value}"]
        log = (self.log_dir / f"{name}.log").open("wb")
        self.procs[name] = subprocess.Popen(args, env=self.env, stdout=log,
                                            stderr=subprocess.STDOUT)

    def assert_alive(self) -> None:
        dead = {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}
        assert not dead, f"nodes exited: {dead}; logs in {self.log_dir}"

    def stop(self) -> dict[str, int]:
        """SIGINT every process; return the exit codes (SIGKILL after 10 s)."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        codes = {}
        for name, proc in self.procs.items():
            try:
                codes[name] = proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                codes[name] = proc.wait()
        return codes


class Probe:
    """An in-process node that records the sim topics and publishes commands."""

    def __init__(self, domain: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node("sim_test_probe", context=self.context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clock: list[float] = []
        self.truth: list[Odometry] = []
        self.joints: list[JointState] = []
        self.encoders: list[JointState] = []
        self.imu: list[Imu] = []
        self.diagnostics: list[DiagnosticArray] = []
        for msg_type, topic, store in (
            (Clock, topics.CLOCK, None), (Odometry, topics.GROUND_TRUTH, self.truth),
            (JointState, topics.SIM_JOINT_STATES, self.joints),
            (JointState, topics.ENCODERS, self.encoders), (Imu, topics.IMU, self.imu),
            (DiagnosticArray, topics.DIAGNOSTICS, self.diagnostics),
        ):
            # A deep queue: a probe starved of CPU (shared machine) loses no samples.
            qos = QoSProfile(depth=RECORD_DEPTH, reliability=profile_for(topic.qos).reliability)
            self.node.create_subscription(msg_type, topic.name, self._recorder(store), qos)
        self.wheel_pub = self.node.create_publisher(JointState, topics.WHEEL_CMD.name,
                                                    profile_for(topics.WHEEL_CMD.qos))
        self.arm_pub = self.node.create_publisher(JointState, topics.ARM_CMD.name,
                                                  profile_for(topics.ARM_CMD.qos))

    def _recorder(self, store: list[Any] | None) -> Callable[[Any], None]:
        def record(msg: Any) -> None:
            if store is None:
                self.clock.append(stamp_to_s(msg.clock))
            else:
                store.append(msg)
        return record

    @property
    def sim_time(self) -> float:
        """The latest /clock (s), 0 before the first."""
        return self.clock[-1] if self.clock else 0.0

    def spin_until(self, done: Callable[[], bool], timeout_s: float = 20.0,
                   tick: Callable[[], None] | None = None) -> None:
        """Spin until ``done()``; call ``tick`` every ~10 ms of wall time meanwhile."""
        deadline = time.monotonic() + timeout_s
        next_tick = time.monotonic()
        while not done():
            assert time.monotonic() < deadline, "timed out waiting"
            self.executor.spin_once(timeout_sec=0.002)
            if tick is not None and time.monotonic() >= next_tick:
                tick()
                next_tick = time.monotonic() + 0.01

    def spin_sim(self, duration_s: float, tick: Callable[[], None] | None = None) -> None:
        """Spin for ``duration_s`` of sim time."""
        end = self.sim_time + duration_s
        self.spin_until(lambda: self.sim_time >= end, timeout_s=20.0 + 20.0 * duration_s,
                        tick=tick)

    def send_wheels(self, names: Sequence[str], velocities: Sequence[float],
                    stamp_s: float | None = None) -> None:
        msg = JointState(name=list(names), velocity=[float(v) for v in velocities])
        seconds = self.sim_time if stamp_s is None else stamp_s
        msg.header.stamp = ns_to_stamp(round(1e9 * seconds))
        self.wheel_pub.publish(msg)

    def send_arm(self, names: Sequence[str], positions: Sequence[float]) -> None:
        msg = JointState(name=list(names), position=[float(v) for v in positions])
        msg.header.stamp = ns_to_stamp(round(1e9 * self.sim_time))
        self.arm_pub.publish(msg)

    def latest_diagnostic(self, status_name: str) -> dict[str, str] | None:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == status_name:
                    return {kv.key: kv.value for kv in status.values}
        return None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def live_processes_on_domain(dom: str) -> list[int]:
    """The pids (other than this process) whose environment has ROS_DOMAIN_ID=``dom``:
    what a run on that domain left alive."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"ROS_DOMAIN_ID={dom}".encode() in environ:
            pids.append(int(entry.name))
    return pids
