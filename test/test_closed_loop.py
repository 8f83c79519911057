"""Closed loop on the physical plant, measured on ground truth (issue: closed loop).

Runs of the `omni-humanoid run` harness, exactly as a user types it, and a live stack for
the arm check (the faults, bad goals included, are test_faults.py's). Every number is
read from the recorded bag (metrics.json is computed from /sim/ground_truth and recorded
stamps) or from the plant's ground truth directly, never from the controller's own
estimate.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import frame_checks
import numpy as np
import pytest
import rclpy
import yaml
from foxglove_client import Session, collect
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from sim_graph_support import domain_id, live_processes_on_domain

from omni_humanoid_core.arm_kinematics import forward_kinematics
from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_core.kinematics import BaseKinematics
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import stamp_to_s
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_sim.config import PlantNodeConfig
from omni_humanoid_sim.robot_model import SHIPPED_URDF
from omni_humanoid_tools.harness import golden
from omni_humanoid_tools.harness.processes import ProcessGroup
from omni_humanoid_tools.harness.scenario import load_scenario
from omni_humanoid_tools.harness.stack import node_overrides, node_set, params_files_for

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
FOUR_POINTS = REPO / "config" / "scenarios" / "four_points.yaml"
CLI = [sys.executable, "-m", "omni_humanoid_tools.harness.cli"]



def write_scenario(tmp: Path, name: str, **changes: Any) -> Path:
    data = yaml.safe_load(FOUR_POINTS.read_text())
    data.update(name=name, **changes)
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def run_cli(scenario: Path, out: Path, offset: int, *extra: str) -> tuple[int, str, Path]:
    """`omni-humanoid run` as a subprocess; returns (exit code, output, run directory)."""
    env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=str(domain_id()))
    proc = subprocess.run([*CLI, "run", str(scenario), "--out", str(out), *extra], env=env,
                          capture_output=True, text=True, timeout=400, check=False)
    runs = sorted(p for p in out.iterdir() if p.is_dir())
    return proc.returncode, proc.stdout + proc.stderr, runs[-1] if runs else out


def run_cli_watched(scenario: Path, out: Path) -> tuple[int, str, Path, Session]:
    """`omni-humanoid run --foxglove PORT` as a subprocess, with a Foxglove client
    subscribed to /wheel_cmd and /tf for the whole run; returns (exit code, output, run
    directory, what the client got)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = int(sock.getsockname()[1])
    env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=str(domain_id()))
    proc = subprocess.Popen([*CLI, "run", str(scenario), "--out", str(out), "--foxglove",
                             str(port)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        session = asyncio.run(collect(f"ws://127.0.0.1:{port}",
                                      [topics.WHEEL_CMD.name, topics.TF.name],
                                      lambda _s: proc.poll() is not None, timeout_s=300.0))
        output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    runs = sorted(p for p in out.iterdir() if p.is_dir())
    return proc.returncode, output, runs[-1] if runs else out, session


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """The recorded routes: free-running at real time, the noisy cascade, with the live
    view's bridge serving a Foxglove client all the way; in lockstep
    (exact, repeatable numbers) the golden routes of :mod:`golden` (the cascade noise-free
    and noisy, the PID, a 30-degree start, the time-optimal reference). The free-running
    run goes first and alone (its timing depends on the load); the lockstep runs then go
    two at a time (their bags do not depend on it)."""
    tmp = tmp_path_factory.mktemp("routes")
    scenarios = {"free_running": (write_scenario(tmp, "four_points_free",
                                                 sensor_noise="default"), ())}
    scenarios.update((name, (golden.write_variant(REPO, name, tmp), golden.LOCKSTEP_FLAGS))
                     for name in golden.VARIANTS)

    def run(i: int, key: str) -> dict[str, Any]:
        scenario, extra = scenarios[key]
        session = None
        if key == "free_running":
            code, output, run_dir, session = run_cli_watched(scenario, tmp / key)
        else:
            code, output, run_dir = run_cli(scenario, tmp / key, i, *extra)
        metrics_path = run_dir / "metrics.json"
        assert metrics_path.is_file(), f"{key}: no metrics.json (exit {code})\n{output[-3000:]}"
        print(f"\n{key}: exit {code}\n" + "\n".join(output.splitlines()[-14:]))
        return {"code": code, "output": output, "dir": run_dir, "session": session,
                "metrics": json.loads(metrics_path.read_text())}

    keys = list(scenarios)
    results = {keys[0]: run(0, keys[0])}
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {key: pool.submit(run, i, key) for i, key in enumerate(keys) if i > 0}
        results.update((key, future.result()) for key, future in futures.items())
    return results


def wheel_speed_limit() -> float:
    """The largest wheel rate the per-axis velocity limits can ask for (rad/s)."""
    cfg = load_robot_config()
    kin = BaseKinematics.from_geometry(cfg.base)
    limits = np.array([0.4, 0.4, 1.0])  # config/cascade.yaml max_velocity
    corners = np.array([[sx, sy, sw] for sx in (-1, 1) for sy in (-1, 1) for sw in (-1, 1)])
    return float(np.max(np.abs((corners * limits) @ kin.inverse_matrix.T)))


#: The targets the docs promise for a lockstep route (docs/design.md "Targets"):
#: every goal within 5 mm of its point, at most 10 mm off the segment, the heading within
#: 0.5 degrees; with the time-optimal reference, the route within 1.15x the bound. The
#: exact numbers of each route are the golden file's (test_lockstep_routes_match_golden).
FINAL_ERROR_TARGET_M = 0.005
CROSS_TRACK_TARGET_M = 0.010
HEADING_TARGET_RAD = math.radians(0.5)
TIME_RATIO_TARGET = 1.15


@pytest.mark.parametrize("key", list(golden.VARIANTS))
def test_lockstep_routes_meet_the_targets(runs: dict[str, dict[str, Any]], key: str) -> None:
    m = runs[key]["metrics"]
    assert runs[key]["code"] == 0
    assert m["reached_count"] == m["goal_count"] == len(golden.VARIANTS[key].get("goals", [0] * 4))
    errors = [g["final_error_m"] for g in m["goals"]]
    assert max(errors) <= FINAL_ERROR_TARGET_M, "true final errors (m): " + ", ".join(
        f"{e:.4f}" for e in errors)
    assert m["max_deviation_m"] <= CROSS_TRACK_TARGET_M
    assert m["max_heading_deviation_rad"] <= HEADING_TARGET_RAD
    if key == "reference":
        assert m["time_ratio"] <= TIME_RATIO_TARGET


def test_lockstep_routes_match_golden(runs: dict[str, dict[str, Any]]) -> None:
    """Every route metric of every golden route, against test/golden/lockstep_metrics.json
    (rebuilt by `omni-humanoid golden`), within golden.RELATIVE_TOLERANCE."""
    expected = golden.load_golden(REPO)
    assert set(expected) == set(golden.VARIANTS)
    found = [d for key in golden.VARIANTS
             for d in golden.differences(expected[key],
                                         golden.route_metrics(runs[key]["metrics"],
                                                              runs[key]["dir"]), key)]
    assert not found, "moved from the golden file:\n" + "\n".join(found[:40])


def test_cascade_wheel_commands_within_limits(runs: dict[str, dict[str, Any]]) -> None:
    m = runs["cascade"]["metrics"]
    assert 0.0 < m["max_wheel_cmd_radps"] <= wheel_speed_limit() * 1.001


def test_observer_tracks_ground_truth(runs: dict[str, dict[str, Any]]) -> None:
    """The estimate the loops run on, against the plant's truth over the whole record: a
    goal is announced on the estimate, so its error must sit well inside the 5 mm target
    of a goal (at most 2 mm RMS, 4 mm at worst per axis)."""
    for run in ("cascade", "cascade_noisy", "pid", "reference"):
        error = runs[run]["metrics"]["observer"]
        assert error["position_rms_m"] <= 0.002, (run, error)
        assert max(error["x_max_m"], error["y_max_m"]) <= 0.004, (run, error)

def test_pid_baseline_is_run_recorded_and_compared(runs: dict[str, dict[str, Any]]) -> None:
    m = runs["pid"]["metrics"]
    assert m["controller"] == "pid"
    assert m["reached_count"] == m["goal_count"] == 4
    proc = subprocess.run([*CLI, "compare", str(runs["cascade"]["dir"]), str(runs["pid"]["dir"]),
                           "--out", str(runs["pid"]["dir"].parent / "overlay.png")],
                          capture_output=True, text=True, timeout=120, check=True)
    print("\n" + proc.stdout)
    assert "cascade" in proc.stdout and "pid" in proc.stdout
    assert (runs["pid"]["dir"].parent / "overlay.png").stat().st_size > 10_000


def test_free_running_route_keeps_real_time_and_its_rates(runs: dict[str, dict[str, Any]]
                                                          ) -> None:
    """The real-time path (no lockstep, the plant paced at rtf 1 against the wall clock),
    with the foxglove_bridge serving a client that watches /wheel_cmd and /tf all along:
    every goal is reached (the harness once sent the goals when the recorder and the
    bridge listened, before the position loop did, and the route never started), real
    time is kept and each loop ticks at its rate."""
    run = runs["free_running"]
    m = run["metrics"]
    assert run["code"] == 0 and m["reached_count"] == m["goal_count"] == 4
    assert "foxglove port" in run["output"]
    assert len(run["session"].messages[topics.WHEEL_CMD.name]) > 1000
    assert run["session"].messages[topics.TF.name]
    assert max(g["final_error_m"] for g in m["goals"]) <= 0.02
    assert m["max_deviation_m"] <= 0.03
    rtf = re.search(r"CPU while the route ran \(([\d.]+) s wall, rtf ([\d.]+)\)", run["output"])
    assert rtf is not None and float(rtf.group(2)) >= 0.95, run["output"][-2000:]
    for node, loop in m["loops"].items():
        assert loop["achieved_rate_hz"] >= 0.99 * loop["configured_rate_hz"], (node, loop)
        assert loop["duplicate_ticks"] == 0, (node, loop)


def test_the_reference_shortens_the_route(runs: dict[str, dict[str, Any]]) -> None:
    """The Ruckig reference (reference_trajectory, off by default) against the per-axis
    trapezoid bound of analyze (17.0 s for four_points at the shipped limits): the route
    takes at most 1.15x the bound (test_lockstep_routes_meet_the_targets) and at least
    0.2 of the bound less than the same noisy route without the reference."""
    m = runs["reference"]["metrics"]
    assert m["time_optimal_bound_s"] == pytest.approx(17.0, abs=0.01)
    assert m["time_ratio"] < runs["cascade_noisy"]["metrics"]["time_ratio"] - 0.2
    assert m["reference_rms_m"] is not None and m["reference_estimate_rms_m"] is not None
    assert m["reference_estimate_rms_m"] < m["reference_rms_m"] <= FINAL_ERROR_TARGET_M


# --- the harness itself (before the live stack, which would load the machine) ----------


def test_lockstep_bag_has_tf_agreeing_with_the_odometry(runs: dict[str, dict[str, Any]]
                                                        ) -> None:
    """/tf and /tf_static decode with rosbags' Jazzy typestore; each /tf composes to the
    /observer/odom or /sim/ground_truth pose it was built from, and each /joint_states has
    a /tf at its stamp with every moving joint of the URDF at its position, to 1e-9
    (frame_checks)."""
    matched = frame_checks.check_tf(runs["cascade"]["dir"])
    assert matched["/observer/odom"] > 1000 and matched["/sim/ground_truth"] > 1000
    assert matched["/joint_states"] > 10


def test_lockstep_bag_frame_ids_are_urdf_links_or_documented(runs: dict[str, dict[str, Any]]
                                                             ) -> None:
    seen = frame_checks.check_frame_ids(runs["cascade"]["dir"])
    assert seen["/odom"] == {"odom", "base_footprint"}
    # /tf: both trees, and every link a moving joint turns, with that joint's parent.
    moving = JointFrames.from_urdf(SHIPPED_URDF.read_text()).joints
    assert seen["/tf"] == {"odom", "base_footprint", "base_link", "world",
                           "ground_truth/base_footprint", "ground_truth/base_link",
                           *(j.child for j in moving), *(j.parent for j in moving)}
    assert seen["/tf_static"] <= frame_checks.urdf_links() | {"world", "odom"}


def test_lockstep_bag_has_robot_description_and_every_joint(runs: dict[str, dict[str, Any]]
                                                            ) -> None:
    """/robot_description is the shipped URDF, once; /joint_states names every non-fixed
    joint of it (the 40 rollers included) at display_rate_hz."""
    bag = runs["cascade"]["dir"]
    descriptions = [m.data for _, m in frame_checks.messages(bag, {"/robot_description"})]
    assert descriptions == [SHIPPED_URDF.read_text()]
    moving = {j.get("name") for j in ET.fromstring(descriptions[0]).iter("joint")
              if j.get("type") != "fixed"}
    states = [m for _, m in frame_checks.messages(bag, {"/joint_states"})]
    assert len(moving) == 51 and all(set(m.name) == moving for m in states)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states]
    period = 1.0 / PlantNodeConfig().display_rate_hz
    assert np.diff(stamps) == pytest.approx(period, abs=1e-9)


@pytest.mark.parametrize(("changes", "key"), [
    ({"tolerance": -1.0}, "tolerance: must be positive"),
    ({"goals": [[1.0, 0.0], [2.0]]}, "goals[1]: expected [x, y]"),
    ({"tolerence": 0.01}, "unknown key 'tolerence'"),
    ({"params": {"position_loop": {"horizon": 1.0}}}, "params: position_loop has no parameter"),
])
def test_bad_scenario_exits_2_naming_the_file_and_the_key(
        tmp_path: Path, changes: dict[str, Any], key: str) -> None:
    path = write_scenario(tmp_path, "bad", **changes)
    proc = subprocess.run([*CLI, "run", str(path)], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 2
    assert f"error: {path}: {key}" in proc.stderr


def _policies(pids: list[int]) -> set[int]:
    """The scheduling policies of every thread of ``pids``."""
    found = set()
    for pid in pids:
        for tid in os.listdir(f"/proc/{pid}/task"):
            try:
                found.add(os.sched_getscheduler(int(tid)))
            except ProcessLookupError:  # the thread ended meanwhile
                continue
    return found


def test_sigint_stops_every_node_and_exits_1(tmp_path: Path) -> None:
    path = write_scenario(tmp_path, "interrupted", sensor_noise="none")
    dom = str(domain_id())
    env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=dom, PYTHONUNBUFFERED="1")
    harness = subprocess.Popen([*CLI, "run", str(path), "--out", str(tmp_path / "out")],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    assert harness.stdout is not None
    lines = []
    for line in harness.stdout:
        lines.append(line)
        if "sending goals" in line:
            break
    assert len(live_processes_on_domain(dom)) >= 9, "".join(lines)
    # Every thread of every node, the DDS ones too, runs under the harness's SCHED_BATCH.
    assert _policies(live_processes_on_domain(dom)) == {os.SCHED_BATCH}
    harness.send_signal(signal.SIGINT)
    rest, _ = harness.communicate(timeout=60)
    assert harness.returncode == 1, "".join(lines) + rest
    assert live_processes_on_domain(dom) == []
    assert "stopped:" in rest and "SIGKILL" not in rest
    # every node ended on the first SIGINT with exit code 0 and logged no traceback
    outcomes = re.findall(r"(\w+) \((SIG\w+), exit (-?\d+)\)", rest)
    assert len(outcomes) >= 9 and all(o[1:] == ("SIGINT", "0") for o in outcomes), outcomes
    logs = list((tmp_path / "out").glob("*/logs/*.log"))
    assert len(logs) >= 9
    for log in logs:
        assert "Traceback" not in log.read_text(errors="replace"), log


# --- a live stack for bad inputs, arms and faults --------------------------------------


class Probe:
    """Publishes goals and arm targets; records ground truth and joint states."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node("closed_loop_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.truth: list[tuple[float, np.ndarray, float]] = []  # (t, xy, speed)
        self.joints: JointState | None = None
        self.goal_pub = self.node.create_publisher(
            PointStamped, topics.GOAL_POINT.name, profile_for(topics.GOAL_POINT.qos))
        self.path_pub = self.node.create_publisher(
            PathMsg, topics.GOAL_PATH.name, profile_for(topics.GOAL_PATH.qos))
        self.arm_pub = self.node.create_publisher(
            PointStamped, topics.ARM_TARGET.name, profile_for(topics.ARM_TARGET.qos))
        self.node.create_subscription(Odometry, topics.GROUND_TRUTH.name, self._on_truth,
                                      profile_for(topics.GROUND_TRUTH.qos))
        self.node.create_subscription(JointState, topics.SIM_JOINT_STATES.name,
                                      self._on_joints, profile_for(topics.SIM_JOINT_STATES.qos))

    def _on_truth(self, msg: Odometry) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        speed = math.hypot(v.x, v.y)
        self.truth.append((stamp_to_s(msg.header.stamp), np.array([p.x, p.y]), speed))

    def _on_joints(self, msg: JointState) -> None:
        self.joints = msg

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    def sim_time(self) -> float:
        return self.truth[-1][0] if self.truth else 0.0

    def spin_sim(self, seconds: float) -> None:
        end = self.sim_time() + seconds
        self.wait_until(lambda: self.sim_time() >= end, 60.0 + 5 * seconds, f"{seconds} s sim")

    def point(self, x: float, y: float, frame: str = "odom", z: float = 0.0) -> PointStamped:
        msg = PointStamped()
        msg.header.frame_id = frame
        msg.point.x, msg.point.y, msg.point.z = x, y, z
        return msg

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ProcessGroup, Probe]]:
    """The cascade stack (noise-free sensors) without the recorder, and a probe."""
    tmp = tmp_path_factory.mktemp("stack")
    scenario = load_scenario(write_scenario(tmp, "stack", sensor_noise="none"))
    dom = str(domain_id())
    env = dict(os.environ, ROS_DOMAIN_ID=dom, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    group = ProcessGroup(env, tmp)
    overrides = node_overrides(scenario, tmp / "unused_bag", 1.0)
    for name in node_set("cascade"):
        group.start(name, params_files_for(name, overrides.get(name, {}), tmp))
    probe = Probe(int(dom))
    try:
        probe.wait_until(lambda: probe.sim_time() > 1.0 and probe.joints is not None
                         and probe.goal_pub.get_subscription_count() >= 1
                         and probe.arm_pub.get_subscription_count() >= 1, 90.0, "the stack")
        yield group, probe
    finally:
        probe.close()
        group.stop(list(group.procs))
        group.close_logs()


def test_arm_target_within_reach_is_reached(stack: tuple[ProcessGroup, Probe]) -> None:
    _, probe = stack
    arm = load_robot_config().arms
    target = np.array([0.35, 0.20])  # x forward, z up, from the left shoulder
    probe.arm_pub.publish(probe.point(float(target[0]), 0.0, "left_arm_base_link",
                                     float(target[1])))
    names = arm.joint_names("left_arm")

    def hand_error() -> float:
        msg = probe.joints
        assert msg is not None
        theta = [msg.position[list(msg.name).index(n)] for n in names]
        return float(np.linalg.norm(forward_kinematics(theta, arm.link_lengths_m) - target))

    probe.wait_until(lambda: hand_error() < 0.005, 60.0, "the hand within 5 mm")
    probe.spin_sim(0.5)
    assert hand_error() < 0.005
