"""Lockstep (docs/lockstep.md): two runs of one scenario and seed are identical bit for bit,
also with a CPU-bound process beside one of them; a node killed mid-run ends it as
documented; the plant gives up on a chain that stops answering."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from sim_graph_support import domain_id, live_processes_on_domain

from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import joint_state_bytes
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.runtime import PUBLISHED_LOG
from omni_humanoid_tools.bag.reader import BagReader

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "omni_humanoid_tools.harness.cli"]
WHEELS = ("wheel_fl", "wheel_rl", "wheel_rr", "wheel_fr")  # config/robot.yaml



def short_route(tmp: Path) -> Path:
    """One diagonal goal, default sensor noise (every noise source in play)."""
    path = tmp / "short.yaml"
    path.write_text(yaml.safe_dump({
        "name": "short", "goals": [[0.4, 0.25]], "tolerance": 0.01, "timeout": 30.0,
        "seed": 3, "sensor_noise": "default"}))
    return path


def run_lockstep(scenario: Path, out: Path, offset: int, *extra: str) -> tuple[int, str, Path]:
    proc = start_lockstep(scenario, out, *extra)
    return finish_lockstep(proc, out)


def start_lockstep(scenario: Path, out: Path, *extra: str, dom: int | None = None
                   ) -> subprocess.Popen[str]:
    env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=str(domain_id() if dom is None else dom),
               PYTHONUNBUFFERED="1")
    return subprocess.Popen([*CLI, "run", str(scenario), "--out", str(out), "--lockstep",
                             "--rtf", "0", *extra], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def finish_lockstep(proc: subprocess.Popen[str], out: Path, before: str = ""
                    ) -> tuple[int, str, Path]:
    output, _ = proc.communicate(timeout=240)
    runs = sorted(p for p in out.iterdir() if p.is_dir())
    return proc.returncode, before + output, runs[-1]


def stall_recorder(proc: subprocess.Popen[str], dom: int, after_s: float, for_s: float) -> str:
    """Stop the recorder of the run ``proc`` on ``dom`` (SIGSTOP: every thread, its DDS
    readers too) ``after_s`` after the goals are sent, for ``for_s`` of wall time; returns
    the run's output so far."""
    assert proc.stdout is not None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if "sending goals" in line:
            break
    time.sleep(after_s)
    recorders = [pid for pid in live_processes_on_domain(str(dom))
                 if b"recorder_node" in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert len(recorders) == 1, ("".join(lines), recorders)
    os.kill(recorders[0], signal.SIGSTOP)
    try:
        time.sleep(for_s)
    finally:
        os.kill(recorders[0], signal.SIGCONT)
    return "".join(lines)


def plant_diagnostics(bag_dir: Path) -> list[dict[str, str]]:
    """The values of every plant status in the bag's /diagnostics, in order."""
    with BagReader(bag_dir) as bag:
        arrays = [deserialize_message(data, DiagnosticArray)
                  for topic, _log, data in bag.raw_messages()
                  if topic == topics.DIAGNOSTICS.name]
    return [{v.key: v.value for v in status.values}
            for array in arrays for status in array.status if status.name == "plant"]


def bag_messages(bag_dir: Path) -> list[tuple[str, int, bytes]]:
    """Every message of the bag but /diagnostics (whose reports follow the wall clock):
    (topic, log time ns, CDR bytes), in the bag's order."""
    with BagReader(bag_dir) as bag:
        return [m for m in bag.raw_messages() if m[0] != topics.DIAGNOSTICS.name]


def published_counts(bag_dir: Path) -> Counter[str]:
    """What the run's nodes logged as published when they stopped, per topic."""
    counts: Counter[str] = Counter()
    for log in (bag_dir / "logs").glob("*.log"):
        for line in log.read_text().splitlines():
            _, found, rest = line.partition(f"] {PUBLISHED_LOG}")
            for item in rest.split(", ") if found and rest else []:
                topic, _, n = item.rpartition(" ")
                counts[topic] += int(n)
    return counts


def test_lockstep_runs_are_identical_and_lose_nothing(tmp_path: Path) -> None:
    """Runs A and B at once, multi-process, with a CPU-bound process beside them (four
    processes' worth of load on two cores), and A's recorder stopped (SIGSTOP) for 2 s
    mid-run; then run C with every node in one process (--compose), unloaded. All three
    end at the same sim time and record the same bag, message for message: number, order,
    log time and bytes (docs/lockstep.md#the-end); each bag holds every message the nodes
    published on every recorded topic, and A's plant waited for its recorder
    (docs/lockstep.md#nothing-lost)."""
    scenario = short_route(tmp_path)
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    dom_a = domain_id()
    try:
        procs = [start_lockstep(scenario, tmp_path / "a", dom=dom_a),
                 start_lockstep(scenario, tmp_path / "b")]
        before_a = stall_recorder(procs[0], dom_a, after_s=1.0, for_s=2.0)
        (code_a, out_a, bag_a), (code_b, out_b, bag_b) = (
            finish_lockstep(procs[0], tmp_path / "a", before_a),
            finish_lockstep(procs[1], tmp_path / "b"))
    finally:
        burner.kill()
        burner.wait()
    assert code_a == 0, out_a[-3000:]
    assert code_b == 0, out_b[-3000:]
    code_c, out_c, bag_c = run_lockstep(scenario, tmp_path / "c", 4, "--compose")
    assert code_c == 0, out_c[-3000:]
    reach = [json.loads((bag / "metrics.json").read_text())["goals"][0]["reach_time_s"]
             for bag in (bag_a, bag_b, bag_c)]
    assert reach[0] == reach[1] == reach[2]  # the goal is announced at the same tick
    end_ns = round((reach[0] + 0.5) * 1e9)  # end_after_last_goal_s: the default 0.5 s
    a = bag_messages(bag_a)
    stamps = [cdr.header_stamp_ns(data) for topic, _log, data in a
              if topic == topics.GROUND_TRUTH.name]
    assert stamps[-1] == end_ns and len(stamps) == end_ns // 4_000_000 + 1  # 250 Hz from 0
    for other in (bag_b, bag_c):
        b = bag_messages(other)
        assert len(a) == len(b), (other.name, len(a), len(b))
        first_difference = next((k for k, (x, y) in enumerate(zip(a, b, strict=True))
                                 if x != y), None)
        assert first_difference is None, (
            f"{other.name} differs from message {first_difference} on: "
            f"{a[first_difference][:2]} against {b[first_difference][:2]}")
    waits = [d for d in plant_diagnostics(bag_a)
             if d.get("lockstep_waiting_for", "").startswith("recorder: /recorder/progress")]
    assert waits, "A's plant never reported a wait for its recorder"
    assert float(plant_diagnostics(bag_a)[-1]["recorder_wait_s"]) >= 1.0
    for bag in (bag_a, bag_b, bag_c):  # nothing lost
        published = published_counts(bag)
        recorded = Counter(topic for topic, _log, _data in bag_messages(bag))
        assert published[topics.WHEEL_CMD.name] == recorded[topics.WHEEL_CMD.name] > 0
        lost = {t: (n, recorded[t]) for t, n in published.items()
                if t not in (topics.DIAGNOSTICS.name, topics.RECORDER_PROGRESS.name)
                and recorded[t] != n}
        assert not lost, (bag.name, lost)


def test_killing_a_loop_in_lockstep_ends_the_run_with_an_error(tmp_path: Path) -> None:
    dom = str(domain_id())
    env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=dom, PYTHONUNBUFFERED="1")
    harness = subprocess.Popen(
        [*CLI, "run", str(REPO / "config" / "scenarios" / "four_points.yaml"), "--out",
         str(tmp_path / "out"), "--lockstep", "--rtf", "1"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert harness.stdout is not None
    for line in harness.stdout:
        if "sending goals" in line:
            break
    time.sleep(3.0)
    victims = [pid for pid in live_processes_on_domain(dom)
               if b"velocity_loop_node" in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert len(victims) == 1
    killed = time.monotonic()
    os.kill(victims[0], signal.SIGKILL)
    rest, _ = harness.communicate(timeout=60)
    ended_s = time.monotonic() - killed
    assert harness.returncode == 1, rest
    assert "exited during the run" in rest and "velocity_loop" in rest, rest
    assert ended_s < 15.0  # reported at once; the others stopped within their SIGINT grace
    assert live_processes_on_domain(dom) == []


def plant_with_stand_in(tmp_path: Path, answers: int, *params: str
                        ) -> tuple[int | None, str, list[int], list[str]]:
    """A lockstep plant (timeout 1 s, ``params`` added) and a stand-in controller that
    answers its first ``answers`` ticks: the plant's exit code and log, the stamps
    answered and the plant's ERROR messages on /diagnostics."""
    dom = str(domain_id())
    env = dict(os.environ, ROS_DOMAIN_ID=dom, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    log = (tmp_path / "plant.log").open("wb")
    args = ["lockstep:=true", "rtf:=0.0", "lockstep_timeout_s:=1.0", *params]
    plant = subprocess.Popen(
        [sys.executable, "-m", "omni_humanoid_sim.plant_node", "--ros-args",
         *(part for arg in args for part in ("-p", arg))],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(dom))
    node = Node("lockstep_stand_in", context=context)
    lockstep = profile_for(topics.WHEEL_CMD.qos, lockstep=True)
    cmd_pub = node.create_publisher(JointState, topics.WHEEL_CMD.name, lockstep)
    answered: list[int] = []
    errors: list[str] = []

    def on_truth(data: bytes) -> None:
        stamp = cdr.header_stamp_ns(data)
        if len(answered) < answers and stamp not in answered:
            answered.append(stamp)
            cmd_pub.publish(joint_state_bytes(stamp, WHEELS, velocity=(1.0, 1.0, 1.0, 1.0)))

    def on_diagnostics(msg: DiagnosticArray) -> None:
        errors.extend(s.message for s in msg.status if s.name == "plant" and s.level == b"\x02")

    node.create_subscription(Odometry, topics.GROUND_TRUTH.name, on_truth, lockstep, raw=True)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, on_diagnostics,
                             profile_for(topics.DIAGNOSTICS.qos))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 60.0
        while plant.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):  # the last diagnostics
            executor.spin_once(timeout_sec=0.05)
    finally:
        if plant.poll() is None:
            plant.kill()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        log.close()
    return plant.returncode, (tmp_path / "plant.log").read_text(), answered, errors


def test_plant_ends_a_lockstep_run_whose_chain_stops_answering(tmp_path: Path) -> None:
    """A stand-in controller answers 50 ticks and falls silent; the plant reports which
    command it waited for and exits 1 after its timeout (1 s here)."""
    code, text, answered, errors = plant_with_stand_in(tmp_path, 50)
    assert code == 1, text
    assert len(answered) == 50 and answered[:2] == [0, 4_000_000]
    assert "lockstep: no /wheel_cmd stamped 0.200 s" in text and "0.196 s" in text, text
    assert any("no /wheel_cmd stamped 0.200 s" in e for e in errors), errors


def test_plant_ends_a_lockstep_run_whose_recorder_never_answers(tmp_path: Path) -> None:
    """lockstep_wait_for_recorder with no recorder: the chain answers every tick, the
    plant steps to its window past 0 (0.2 s), waits 1 s and exits 1 naming the recorder."""
    code, text, answered, errors = plant_with_stand_in(
        tmp_path, 10_000, "lockstep_wait_for_recorder:=true")
    assert code == 1, text
    assert answered[-1] == 200_000_000  # 0 + the window: the plant stopped there
    fault = ("lockstep: no /recorder/progress past none after 1.0 s (wall); the recorder "
             "has not taken the messages the plant would step to 0.202 s with")
    assert fault in text, text
    assert any(fault in e for e in errors), errors


def test_a_second_graph_on_the_domain_fails_the_run(tmp_path: Path) -> None:
    """A node of the same name as one of the run's (a stale position loop on the same
    ROS_DOMAIN_ID) would answer the goals too: the run names it and exits 1 (before the
    goals, or during the route if discovery finds it only then)."""
    dom = str(domain_id())
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(dom))
    stray = Node("position_loop", context=context)
    try:
        env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=dom)
        out = tmp_path / "runs"
        proc = subprocess.run([*CLI, "run", str(short_route(tmp_path)), "--out", str(out),
                               "--lockstep", "--rtf", "0", "--compose"], env=env,
                              capture_output=True, text=True, timeout=120, check=False)
    finally:
        stray.destroy_node()
        rclpy.try_shutdown(context=context)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 1, output[-2000:]
    assert (f"ROS_DOMAIN_ID {dom} has nodes this run did not start, or two of one: "
            "position_loop") in output
