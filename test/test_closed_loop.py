"""Closed loop on the physical plant, measured on ground truth (issue: closed loop).

Runs of the `omni-humanoid run` harness, exactly as a user types it, and a live stack for
the arm check (the faults, bad goals included, are test_faults.py's). Every number is
read from the recorded bag (metrics.json is computed from /sim/ground_truth and recorded
stamps) or from the plant's ground truth directly, never from the controller's own
estimate.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rclpy
import yaml
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from sim_graph_support import live_processes_on_domain

from omni_humanoid_core.arm_kinematics import forward_kinematics
from omni_humanoid_core.kinematics import BaseKinematics
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import stamp_to_s
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_tools.harness.processes import ProcessGroup
from omni_humanoid_tools.harness.scenario import load_scenario
from omni_humanoid_tools.harness.stack import node_overrides, node_set, params_files_for

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
FOUR_POINTS = REPO / "config" / "scenarios" / "four_points.yaml"
CLI = [sys.executable, "-m", "omni_humanoid_tools.harness.cli"]


def domain(offset: int) -> str:
    """A ROS_DOMAIN_ID of this test process (101-200), different per use."""
    return str(101 + (os.getpid() * 7 + offset) % 100)


def write_scenario(tmp: Path, name: str, **changes: Any) -> Path:
    data = yaml.safe_load(FOUR_POINTS.read_text())
    data.update(name=name, **changes)
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def run_cli(scenario: Path, out: Path, offset: int, *extra: str) -> tuple[int, str, Path]:
    """`omni-humanoid run` as a subprocess; returns (exit code, output, run directory)."""
    env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=domain(offset))
    proc = subprocess.run([*CLI, "run", str(scenario), "--out", str(out), *extra], env=env,
                          capture_output=True, text=True, timeout=400, check=False)
    runs = sorted(p for p in out.iterdir() if p.is_dir())
    return proc.returncode, proc.stdout + proc.stderr, runs[-1] if runs else out


#: Lockstep runs in one process (--compose): the same bag as one process per node
#: (test_lockstep.py), at about 1 core each, so two of them share the machine.
LOCKSTEP = ("--lockstep", "--rtf", "0", "--compose")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """The recorded routes: in lockstep (exact, repeatable numbers) the cascade noise-free
    and noisy, the PID and a 30-degree start; free-running at real time, the noisy cascade.
    The free-running run goes first and alone (its timing depends on the load); the
    lockstep runs then go two at a time (their bags do not depend on it)."""
    tmp = tmp_path_factory.mktemp("routes")
    variants = {
        "free_running": ("four_points_free", {"sensor_noise": "default"}, ()),
        "cascade": ("four_points_clean", {"sensor_noise": "none"}, LOCKSTEP),
        "cascade_noisy": ("four_points_noisy", {"sensor_noise": "default"}, LOCKSTEP),
        "pid": ("four_points_pid", {"sensor_noise": "none", "controller": "pid"}, LOCKSTEP),
        "yaw30": ("yaw30", {"sensor_noise": "none", "goals": [[1.0, 0.5], [2.0, 2.0]],
                            "initial_pose": {"x": 0.0, "y": 0.0, "yaw": math.radians(30.0)}},
                  LOCKSTEP),
        "reference": ("four_points_reference", {"sensor_noise": "default", "params": {
            node: {"reference_trajectory": True} for node in ("position_loop",
                                                               "velocity_loop")}}, LOCKSTEP),
    }

    def run(i: int, key: str) -> dict[str, Any]:
        name, changes, extra = variants[key]
        code, output, run_dir = run_cli(write_scenario(tmp, name, **changes), tmp / key, i,
                                        *extra)
        metrics_path = run_dir / "metrics.json"
        assert metrics_path.is_file(), f"{key}: no metrics.json (exit {code})\n{output[-3000:]}"
        print(f"\n{key}: exit {code}\n" + "\n".join(output.splitlines()[-14:]))
        return {"code": code, "output": output, "dir": run_dir,
                "metrics": json.loads(metrics_path.read_text())}

    keys = list(variants)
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


def test_cascade_reaches_every_goal(runs: dict[str, dict[str, Any]]) -> None:
    m = runs["cascade"]["metrics"]
    assert runs["cascade"]["code"] == 0
    assert m["reached_count"] == m["goal_count"] == 4


# The lockstep runs repeat bit for bit (test_lockstep.py), so their bounds sit just above
# the numbers they give (in the comments) rather than at the loose targets a free-running
# run needs: any change that makes them worse fails here.


def test_cascade_segments_are_straight(runs: dict[str, dict[str, Any]]) -> None:
    for goal in runs["cascade"]["metrics"]["goals"]:
        assert goal["max_deviation_m"] <= 0.004, goal  # lockstep: 3.4 mm at worst
    assert runs["cascade"]["metrics"]["rms_deviation_m"] <= 0.001  # 0.80 mm


def test_cascade_holds_heading(runs: dict[str, dict[str, Any]]) -> None:
    assert runs["cascade"]["metrics"]["max_heading_deviation_rad"] <= math.radians(0.15)  # 0.12


def test_cascade_wheel_commands_within_limits(runs: dict[str, dict[str, Any]]) -> None:
    m = runs["cascade"]["metrics"]
    assert 0.0 < m["max_wheel_cmd_radps"] <= wheel_speed_limit() * 1.001


def test_cascade_final_error_within_4_5mm(runs: dict[str, dict[str, Any]]) -> None:
    errors = [g["final_error_m"] for g in runs["cascade"]["metrics"]["goals"]]
    # lockstep: 3.9, 3.8, 2.4, 3.7 mm (the 1 cm target with room for the observer; 4.9,
    # 4.6, 4.6, 4.2 mm with the observer and the announcement before 2026-12-24)
    assert max(errors) <= 0.0045, "true final errors (m): " + ", ".join(
        f"{e:.4f}" for e in errors)


def test_noisy_route_reaches_every_goal_within_4_6mm(runs: dict[str, dict[str, Any]]) -> None:
    m = runs["cascade_noisy"]["metrics"]
    assert m["reached_count"] == m["goal_count"] == 4
    errors = [g["final_error_m"] for g in m["goals"]]
    # lockstep: 4.55 mm at worst (the 2 cm target of a noisy route). Before the limits
    # were applied along the body's axes (2026-12-24) 4.3 mm, and 0.23 degrees of heading:
    # this one run is chaotic at that scale, a 1e-12 rad change of the limits' frame
    # alone gives 4.3-5.2 mm and 0.24-0.32 degrees. 5.6 mm with the observer and the
    # announcement before 2026-12-24, 6.4 mm while the heading held was the first
    # estimate, one compass sample 0.5 degrees off.
    assert max(errors) <= 0.0046, "true final errors (m): " + ", ".join(
        f"{e:.4f}" for e in errors)
    assert m["max_deviation_m"] <= 0.0045  # 4.2 mm (4.4 mm, then 6.2 mm, before)
    assert m["max_heading_deviation_rad"] <= math.radians(0.33)  # 0.32 deg (0.65 once)


def test_observer_tracks_ground_truth(runs: dict[str, dict[str, Any]]) -> None:
    # The estimate the loops run on, against the plant's truth over the whole route
    # (lockstep: RMS 0.83 / 1.16 mm, worst 1.5 / 2.2 mm, noise-free / default noise; 3.0
    # / 4.4 mm RMS before the observer's odometry corrections of 2026-12-24).
    for run, rms_m, worst_m in (("cascade", 0.001, 0.002), ("cascade_noisy", 0.0013, 0.0025)):
        error = runs[run]["metrics"]["observer"]
        assert error["position_rms_m"] <= rms_m, (run, error)
        assert max(error["x_max_m"], error["y_max_m"]) <= worst_m, (run, error)


def test_pid_baseline_is_run_recorded_and_compared(runs: dict[str, dict[str, Any]]) -> None:
    m = runs["pid"]["metrics"]
    assert m["controller"] == "pid"
    assert m["reached_count"] == m["goal_count"] == 4
    assert m["max_final_error_m"] <= 0.0045 and m["max_deviation_m"] <= 0.0045  # 4.2, 4.1 mm
    proc = subprocess.run([*CLI, "compare", str(runs["cascade"]["dir"]), str(runs["pid"]["dir"]),
                           "--out", str(runs["pid"]["dir"].parent / "overlay.png")],
                          capture_output=True, text=True, timeout=120, check=True)
    print("\n" + proc.stdout)
    assert "cascade" in proc.stdout and "pid" in proc.stdout
    assert (runs["pid"]["dir"].parent / "overlay.png").stat().st_size > 10_000


def test_free_running_route_keeps_real_time_and_its_rates(runs: dict[str, dict[str, Any]]
                                                          ) -> None:
    """The real-time path (no lockstep, the plant paced at rtf 1 against the wall clock)."""
    run = runs["free_running"]
    m = run["metrics"]
    assert run["code"] == 0 and m["reached_count"] == m["goal_count"] == 4
    assert max(g["final_error_m"] for g in m["goals"]) <= 0.02
    assert m["max_deviation_m"] <= 0.03
    rtf = re.search(r"CPU while the route ran \(([\d.]+) s wall, rtf ([\d.]+)\)", run["output"])
    assert rtf is not None and float(rtf.group(2)) >= 0.95, run["output"][-2000:]
    for node, loop in m["loops"].items():
        assert loop["achieved_rate_hz"] >= 0.99 * loop["configured_rate_hz"], (node, loop)
        assert loop["duplicate_ticks"] == 0, (node, loop)


def test_reference_trajectory_meets_the_time_accuracy_and_heading_targets(
        runs: dict[str, dict[str, Any]]) -> None:
    """The Ruckig reference (reference_trajectory, off by default), against the per-axis
    trapezoid bound of analyze; the targets are 1.15x the bound, 5 mm at every goal, 10 mm
    off the segment and 0.5 degrees of heading. Lockstep, default noise: 19.16 s for a
    17.00 s bound (1.13x; 23.26 s, 1.37x without it), final errors 1.8 / 0.7 / 4.0 /
    4.6 mm, 3.8 mm off the segment, heading 0.31 degrees, 1.95 mm RMS from the reference
    (1.09 mm for the estimate: the rest is the observer's error)."""
    m = runs["reference"]["metrics"]
    assert m["reached_count"] == m["goal_count"] == 4
    assert m["time_optimal_bound_s"] == pytest.approx(17.0, abs=0.01)
    assert m["time_ratio"] <= 1.15
    assert m["time_ratio"] < runs["cascade_noisy"]["metrics"]["time_ratio"] - 0.2
    assert max(g["final_error_m"] for g in m["goals"]) <= 0.005
    # The target. 3.8 mm (5.1 mm with the observer before 2026-12-24).
    assert m["max_deviation_m"] <= 0.010
    assert m["max_heading_deviation_rad"] <= math.radians(0.5)
    assert m["reference_rms_m"] <= 0.002
    assert m["reference_estimate_rms_m"] <= 0.0012


def test_rotated_start_still_drives_straight_segments(runs: dict[str, dict[str, Any]]) -> None:
    m = runs["yaw30"]["metrics"]
    assert m["reached_count"] == 2
    for goal in m["goals"]:
        # lockstep: 1.1 mm at worst (2.0 mm with the observer before 2026-12-24)
        assert goal["max_deviation_m"] <= 0.002, goal
    # The heading held is the initial 30 degrees (the deviation is measured from it).
    assert m["max_heading_deviation_rad"] <= math.radians(0.1)  # 0.04 deg


# --- the harness itself (before the live stack, which would load the machine) ----------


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
    dom = domain(60)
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
    dom = domain(50)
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
    probe.arm_pub.publish(probe.point(float(target[0]), 0.0, "left_arm", float(target[1])))
    names = arm.joint_names("left_arm")

    def hand_error() -> float:
        msg = probe.joints
        assert msg is not None
        theta = [msg.position[list(msg.name).index(n)] for n in names]
        return float(np.linalg.norm(forward_kinematics(theta, arm.link_lengths_m) - target))

    probe.wait_until(lambda: hand_error() < 0.005, 60.0, "the hand within 5 mm")
    probe.spin_sim(0.5)
    assert hand_error() < 0.005
