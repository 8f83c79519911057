"""Integration: the real plant, encoders and imu processes on an isolated ROS domain.

One set of processes serves the module: the bad-command checks run at rest; one drive
(+x at 0.3 m/s, then the command stream stops) feeds the timeout, encoder and IMU checks.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from sim_graph_support import NodeProcesses, Probe, domain_id

from omni_humanoid_core.kinematics import BaseKinematics
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_ros.conversions import stamp_to_s, yaw_from_quaternion

pytestmark = pytest.mark.integration

CFG = load_robot_config()
WHEELS = CFG.base.wheel_names
TIMEOUT_S = 0.2
PULSES = 2048


@dataclass
class Graph:
    procs: NodeProcesses
    probe: Probe


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Graph]:
    domain = domain_id()
    log_dir: Path = tmp_path_factory.mktemp("sim_nodes")
    procs = NodeProcesses(domain, log_dir)
    probe = Probe(domain)
    try:
        # Half real time: a probe starved of CPU for a moment (shared machine) still
        # commands the wheels well within the 0.2 s timeout of sim time.
        procs.start("plant", "omni_humanoid_sim.plant_node",
                    {"rtf": 0.5, "command_timeout": TIMEOUT_S, "diagnostics_period": 0.5})
        procs.start("encoders", "omni_humanoid_sim.encoders_node",
                    {"noise_free": True, "pulses_per_rev": PULSES})
        procs.start("imu", "omni_humanoid_sim.imu_node", {"noise_free": True})
        probe.spin_until(lambda: bool(probe.clock and probe.encoders and probe.imu
                                      and probe.truth), timeout_s=60.0)
        yield Graph(procs, probe)
        procs.assert_alive()
    finally:
        probe.close()
        codes = procs.stop()
    assert all(code == 0 for code in codes.values()), f"exit codes {codes}, logs {log_dir}"


def speeds_between(probe: Probe, start_s: float, end_s: float) -> np.ndarray:
    """Ground-truth planar speeds (m/s) stamped in [start_s, end_s]."""
    return np.array([math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y)
                     for m in probe.truth if start_s <= stamp_to_s(m.header.stamp) <= end_s])


def truth_position(probe: Probe) -> np.ndarray:
    p = probe.truth[-1].pose.pose.position
    return np.array([p.x, p.y])


def test_bad_commands_give_no_motion(graph: Graph) -> None:
    probe = graph.probe
    probe.spin_sim(0.3)  # the robot has settled on its rollers
    start, t0 = truth_position(probe), probe.sim_time
    bad = [
        (list(WHEELS), [5.0, math.nan, 5.0, 5.0]),           # NaN
        (list(WHEELS), [5.0, 5.0, math.inf, 5.0]),           # inf
        ([*WHEELS[:3], "wheel_xx"], [5.0, 5.0, 5.0, 5.0]),   # unknown name
        (list(WHEELS), [5.0, 5.0, 5.0]),                     # wrong length
    ]
    for names, values in bad:
        probe.spin_sim(0.2, tick=lambda n=names, v=values: probe.send_wheels(n, v))
    probe.spin_sim(0.2, tick=lambda: probe.send_arm(["left_arm_elbow"], [math.nan]))
    probe.spin_sim(0.2)
    assert np.linalg.norm(truth_position(probe) - start) < 1e-3
    assert speeds_between(probe, t0, probe.sim_time).max() < 0.005

    def counted() -> bool:
        diag = probe.latest_diagnostic("plant")
        return diag is not None and all(int(diag.get(f"rejected_{key}", "0")) > 0 for key in (
            "wheel_non_finite", "wheel_unknown_name", "wheel_length_mismatch",
            "arm_non_finite"))

    probe.spin_until(counted, timeout_s=10.0)


@dataclass
class Drive:
    sent_s: list[float]

    @property
    def last_command_s(self) -> float:
        return self.sent_s[-1]


@pytest.fixture(scope="module")
def drive(graph: Graph) -> Drive:
    """+x at 0.3 m/s for 1 s of sim time, then silence for 1 s."""
    probe = graph.probe
    rates = BaseKinematics.from_geometry(CFG.base).inverse(np.array([0.3, 0.0, 0.0]))
    sent: list[float] = []

    def command() -> None:
        sent.append(probe.sim_time)
        probe.send_wheels(WHEELS, rates)

    probe.spin_sim(1.0, tick=command)
    probe.spin_sim(1.0)
    return Drive(sent_s=sent)


def test_timeout_stops_the_robot(graph: Graph, drive: Drive) -> None:
    """Speed < 0.01 m/s within timeout + 0.3 s of sim time after the last command."""
    probe, t = graph.probe, drive.last_command_s
    gaps = np.diff(drive.sent_s)
    before = speeds_between(probe, t - 0.3, t)
    assert before.min() > 0.25, f"not at speed: {before.min()}, command gaps {gaps.max()} s"
    kept = speeds_between(probe, t, t + 0.1)
    assert kept.min() > 0.25, f"stopped before the timeout: {kept.min()}"
    after = speeds_between(probe, t + TIMEOUT_S + 0.3, t + 1.0)
    assert after.size > 50 and after.max() < 0.01, after.max()


def test_encoders_within_one_pulse(graph: Graph, drive: Drive) -> None:
    probe = graph.probe
    truth = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in probe.joints}
    errors = []
    for enc in probe.encoders:
        key = (enc.header.stamp.sec, enc.header.stamp.nanosec)
        if key in truth:
            true = dict(zip(truth[key].name, truth[key].position, strict=True))
            errors += [true[n] - p for n, p in zip(enc.name, enc.position, strict=True)]
            assert list(enc.name) == list(WHEELS) and len(enc.velocity) == 0
    errors_a = np.array(errors)
    assert errors_a.size > 400
    assert np.all(errors_a > -1e-9) and np.all(errors_a < 2 * math.pi / PULSES)
    final = probe.encoders[-1].position
    assert max(abs(v) for v in final) > 5.0  # the wheels turned during the drive


def test_imu_matches_truth(graph: Graph, drive: Drive) -> None:
    probe = graph.probe
    truth = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in probe.truth}
    matched = 0
    accel_z = []
    for imu in probe.imu:
        assert imu.header.frame_id == "base_link"
        gt = truth.get((imu.header.stamp.sec, imu.header.stamp.nanosec))
        if gt is None:
            continue
        matched += 1
        assert imu.angular_velocity.z == pytest.approx(gt.twist.twist.angular.z, abs=1e-9)
        assert yaw_from_quaternion(imu.orientation) == pytest.approx(
            yaw_from_quaternion(gt.pose.pose.orientation), abs=1e-6)
        accel_z.append(imu.linear_acceleration.z)
    assert matched > 400
    assert np.mean(accel_z) == pytest.approx(9.81, abs=0.05)
    last = probe.imu[-1]
    assert last.orientation_covariance[0] >= 1e3 and last.orientation_covariance[8] > 0.0
