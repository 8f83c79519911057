"""The fault-injection suite (docs/faults.md): one test per case of the table.

Faults are injected as a user or a failing component would: over the topics, with
signals, with bad files. Cases 1-14 (8c, 8d and 9b too), 16-17, 19-23 and 26 share one
running cascade stack (default sensor noise, free-running at real time, as on a robot:
a fault arrives when it arrives), in the order of this file; the kills come last. Cases
15, 18, 24 and 25 are harness runs. Every result is measured on the plant's ground
truth, or read from the node's own /diagnostics where the case is about what a node
reports.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fault_support import WHEELS, Watch, stamp_ns
from sim_graph_support import domain_id

from omni_humanoid_control.config import PositionLoopConfig
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_core.ticks import NS_PER_S
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.scheduling import SCHED_POLICY_ENV
from omni_humanoid_tools.bag.metadata import read_metadata
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.bag.recorder_node import PUBLISHERS_KEY
from omni_humanoid_tools.harness.processes import ProcessGroup
from omni_humanoid_tools.harness.run import RECORDER_NICENESS
from omni_humanoid_tools.harness.scenario import DEFAULT_SCHED_POLICY, load_scenario
from omni_humanoid_tools.harness.stack import node_overrides, node_set, params_files_for

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "omni_humanoid_tools.harness.cli"]
ROBOT = load_robot_config()
MOTOR_LIMIT = ROBOT.base.max_wheel_speed_rad_s
#: The braking distance's deceleration: decel_fraction * max_acceleration (cascade.yaml).
CONFIGURED_DECEL = 0.7 * 0.8
#: Station keeping at rest (a few mm of dither: encoder quantisation, accelerometer noise).
AT_REST_M = 0.003
#: After a cancel: held where it stopped, no drive back. The drive back this guards against
#: moved 126-247 mm; station keeping right after a stop moved 2.44 mm in one run and
#: 3.05 mm in another in 3 s, quiet station keeping 0.9-2.6 mm in 5 s (the station test).
NO_DRIVE_BACK_M = 0.01



class Stack:
    """The running cascade stack and its probe."""

    def __init__(self, tmp: Path) -> None:
        scenario_path = tmp / "faults.yaml"
        scenario_path.write_text(yaml.safe_dump({
            "name": "faults", "goals": [[0.1, 0.0]], "tolerance": 0.01, "timeout": 60.0,
            "seed": 7, "sensor_noise": "default"}))
        self.scenario = load_scenario(scenario_path)
        self.tmp = tmp
        self.dom = str(domain_id())
        # As `omni-humanoid run` starts a stack: every node under the harness's default
        # scheduling policy, the recorder (started by cases 22-24) at lower priority.
        env = dict(os.environ, ROS_DOMAIN_ID=self.dom, PYTHONUNBUFFERED="1",
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   **{SCHED_POLICY_ENV: DEFAULT_SCHED_POLICY})
        self.group = ProcessGroup(env, tmp)
        self.overrides = node_overrides(self.scenario, tmp / "unused_bag", 1.0)
        for name in node_set("cascade"):
            self.start(name)
        self.watch = Watch(int(self.dom))

    def start(self, name: str, **params: Any) -> None:
        overrides = {**self.overrides.get(name, {}), **params}
        self.group.start(name, params_files_for(name, overrides, self.tmp),
                         niceness=RECORDER_NICENESS if name == "recorder" else 0)

    def close(self) -> None:
        self.watch.close()
        self.group.stop(list(self.group.procs))
        self.group.close_logs()


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    s = Stack(tmp_path_factory.mktemp("faults"))
    try:
        w = s.watch
        w.wait_until(lambda: w.sim_time() > 2.0 and len(w.probe.odom) > 0
                     and w.probe.pubs[topics.GOAL_POINT.name].get_subscription_count() >= 1,
                     90.0, "the stack")
        yield s
    finally:
        s.close()


def still(stack: Stack, seconds: float = 1.0) -> float:
    """Largest true displacement (m) from the position at the start of ``seconds``."""
    w = stack.watch
    t0, start = w.sim_time(), w.position()
    w.spin_sim(seconds)
    return max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))


def settle(stack: Stack, within_m: float = 0.001, window_s: float = 0.5,
           tries: int = 20) -> None:
    """Spin until the robot moves less than ``within_m`` in ``window_s`` of sim time: the
    case before may have left it on its way back to its station. Every case that asserts
    the robot stays put starts with it, so that it measures its own fault only."""
    for _ in range(tries):
        if still(stack, window_s) < within_m:
            return
    raise AssertionError(f"the robot did not settle within {tries * window_s:g} s")


def plant_rejections(stack: Stack, reason: str) -> int:
    return int(stack.watch.diagnostic("plant")[2].get(f"rejected_wheel_{reason}", "0"))


def inject_wheel_commands(stack: Stack, rates: list[float], offset_s: float,
                          count: int = 20, exact_stamp_ns: int | None = None) -> None:
    """Send ``count`` wheel commands, one per 10 ms of wall time, then wait 0.3 s of sim."""
    w = stack.watch
    for _ in range(count):
        stamp = stamp_ns(w, offset_s) if exact_stamp_ns is None else exact_stamp_ns
        w.probe.send_wheels(rates, stamp)
        w.spin_wall(0.01)
    w.spin_sim(0.3)


# -- commands into the plant ------------------------------------------------------------
def rejected_while_still(stack: Stack, reason: str, label: str, rates: list[float],
                         offset_s: float) -> None:
    """Inject 20 commands; all 20 must be rejected for ``reason`` and the robot stay put.
    It settles first, as case 08 does: in one loaded CI run the robot moved 3.3 and 4.6 mm
    during cases 05 and 06 (unsettled after the start or case 04; the log cannot say)."""
    settle(stack)
    before = plant_rejections(stack, reason)
    start = stack.watch.position()
    inject_wheel_commands(stack, rates, offset_s=offset_s)
    moved = float(np.linalg.norm(stack.watch.position() - start))
    after = plant_rejections(stack, reason)
    print(f"\n{label}: {after - before} rejected, moved {moved * 1e3:.2f} mm")
    assert after - before == 20
    assert moved < AT_REST_M


def test_02_stale_wheel_command_is_ignored(stack: Stack) -> None:
    rejected_while_still(stack, "stale", "stale", [10.0] * 4, offset_s=-1.0)


def test_03_future_stamped_wheel_command_is_ignored(stack: Stack) -> None:
    rejected_while_still(stack, "future", "future", [10.0] * 4, offset_s=+1.0)


def test_04_wheel_command_stamped_zero_means_now(stack: Stack) -> None:
    """As documented (docs/plant.md, commands.py): a zero stamp is "now" (hand-typed). The
    probe is a second /wheel_cmd publisher, so its commands, once past the stamp check,
    are rejected by the publisher rule (case 26): as foreign_publisher, not stale."""
    reasons = ("stale", "future", "foreign_publisher")
    before = {r: plant_rejections(stack, r) for r in reasons}
    inject_wheel_commands(stack, [0.0] * 4, offset_s=0.0, exact_stamp_ns=0)
    delta = {r: plant_rejections(stack, r) - before[r] for r in reasons}
    print(f"\nstamp 0: {delta}")
    assert delta == {"stale": 0, "future": 0, "foreign_publisher": 20}


@pytest.mark.parametrize(("case", "value"), [("05_nan", math.nan), ("06_plus_inf", math.inf),
                                              ("06_minus_inf", -math.inf)])
def test_05_06_non_finite_wheel_command_is_ignored(stack: Stack, case: str,
                                                   value: float) -> None:
    rejected_while_still(stack, "non_finite", case, [10.0, value, 10.0, 10.0], offset_s=0.0)


def test_07_huge_wheel_command_is_clamped_at_the_motor_limit(stack: Stack) -> None:
    w = stack.watch
    t0 = w.sim_time()
    foreign = plant_rejections(stack, "foreign_publisher")
    inject_wheel_commands(stack, [1000.0, -1000.0, 1000.0, -1000.0], offset_s=0.0, count=40)
    w.spin_sim(2.0)  # the loops take the robot back to its station
    peak = max(float(np.max(np.abs(r))) for t, r in w.probe.wheel_rates if t >= t0)
    foreign = plant_rejections(stack, "foreign_publisher") - foreign
    print(f"\nhuge: peak wheel speed {peak:.3f} rad/s (limit {MOTOR_LIMIT}); {foreign} of 40 "
          "rejected as a second publisher's")
    # The probe is a second publisher (case 26): its commands never reach the wheels. The
    # clamp itself, on a command that is applied, is test_plant.py's.
    assert foreign == 40
    assert peak <= MOTOR_LIMIT + 1e-6


def station_speed(stack: Stack, seconds: float = 1.0) -> float:
    """The largest true speed (m/s) while the robot keeps station for ``seconds``."""
    w = stack.watch
    t0 = w.sim_time()
    w.spin_sim(seconds)
    return max(s.speed for s in w.truth_since(t0))


def test_26_a_second_wheel_cmd_publisher_is_rejected_and_reported(stack: Stack) -> None:
    """A second controller on /wheel_cmd (the probe): 1 s of well-formed commands of
    5 rad/s on every wheel, stamped now, 100 Hz, between the acceleration loop's own."""
    settle(stack)
    w = stack.watch
    quiet = station_speed(stack)
    before = plant_rejections(stack, "foreign_publisher")
    start, t0 = w.position(), w.sim_time()
    inject_wheel_commands(stack, [5.0] * 4, offset_s=0.0, count=100)
    samples = w.truth_since(t0)
    moved = max(float(np.linalg.norm(s.xy - start)) for s in samples)
    speed = max(s.speed for s in samples)
    level, message, values = w.diagnostic("plant")
    rejected = int(values["rejected_wheel_foreign_publisher"]) - before
    print(f"\nsecond /wheel_cmd publisher: {rejected} of 100 rejected, moved "
          f"{moved * 1e3:.2f} mm, peak speed {speed * 1e3:.1f} mm/s (station keeping "
          f"{quiet * 1e3:.1f}); plant level {level} '{message}', "
          f"publishers {values['/wheel_cmd publishers']}")
    assert rejected == 100
    assert moved < AT_REST_M and speed < 0.02
    assert values["/wheel_cmd publishers"] == "2" and level >= 1


# -- sensor samples into the observer ---------------------------------------------------
def observer_counts(stack: Stack) -> dict[str, int]:
    values = stack.watch.diagnostic("fusion_observer")[2]
    return {k: int(v) for k, v in values.items() if k.startswith(("encoders_", "imu_"))
            and v.isdigit()}


@contextmanager
def world_paused(stack: Stack) -> Iterator[int]:
    """Stop the plant (SIGSTOP), the source of every sensor sample and of sim time; yields
    the newest sensor stamp published (ns). Samples stamped just after it are then in
    order for the observer, and the real streams resume after them: an injection does
    not race the sensors, and no timeout runs meanwhile (sim time stands still)."""
    plant = stack.group.procs["plant"]
    plant.send_signal(signal.SIGSTOP)
    try:
        stack.watch.spin_wall(0.05)  # what was in flight arrives
        yield max(stack.watch.probe.sensor_stamp_ns.values())
        stack.watch.spin_wall(0.05)
    finally:
        plant.send_signal(signal.SIGCONT)
    stack.watch.spin_sim(0.3)


def inject(stack: Stack, topic: str, samples: list[Callable[[int], bytes]]) -> None:
    """Publish ``samples`` (each made from its stamp, ns) with the world paused, stamped
    0.5 ms apart after the newest sensor sample (the sensors' own are 4 ms apart)."""
    with world_paused(stack) as last_ns:
        for k, make in enumerate(samples, start=1):
            stack.watch.probe.publish_raw(topic, make(last_ns + k * 500_000))


def encoder_sample(positions: tuple[float, ...], names: tuple[str, ...] = WHEELS
                   ) -> Callable[[int], bytes]:
    return lambda stamp: cdr.encode_joint_state(cdr.JointStateData(stamp, names, positions))


def test_08_bad_encoder_samples_are_rejected_and_nothing_moves(stack: Stack) -> None:
    # Case 07 throws the robot off its station; a fresh clone's make test once measured
    # 5.05 mm of "motion" here, the loaded stack still bringing it back.
    settle(stack)
    w = stack.watch
    before = observer_counts(stack)
    start, t0 = w.position(), w.sim_time()
    error_before = w.estimate_error()
    inject(stack, topics.ENCODERS.name, [
        encoder_sample((0.0, math.nan, 0.0, 0.0)),
        encoder_sample((0.0, 0.0, math.inf, 0.0)),
        encoder_sample((0.0, 0.0, 0.0), WHEELS[:3]),  # mismatched
        encoder_sample((20.0, -20.0, 20.0, -20.0)),  # one sample 20 rad off: a glitch
    ])
    w.spin_sim(1.0)
    after = observer_counts(stack)
    moved = max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))
    error = w.estimate_error()
    delta = {k: after.get(k, 0) - before.get(k, 0) for k in after}
    print(f"\nencoders: {delta}, moved {moved * 1e3:.2f} mm, estimate error "
          f"{error_before * 1e3:.2f} -> {error * 1e3:.2f} mm")
    assert delta.get("encoders_malformed", 0) == 3  # NaN, inf, mismatched
    # well formed, but the probe's: a second publisher's (before the publisher rule, the
    # jump check caught it as encoders_implausible_jump; case 8b still meets that check)
    assert delta.get("encoders_foreign_publisher", 0) == 1
    assert moved < AT_REST_M
    # The estimate did not take the 20 rad glitch (that would be ~1 m): the error the
    # earlier cases left (a few mm of odometry drift) stays what it was.
    assert abs(error - error_before) < 0.002


def stray_effect(stack: Stack, inject_fault: Callable[[], None]) -> tuple[dict[str, int],
                                                                         float, float, float]:
    """Settle, inject, watch 1 s: (counter deltas, moved m, peak speed m/s, change of the
    estimate's error m)."""
    settle(stack)
    w = stack.watch
    before = observer_counts(stack)
    start, t0 = w.position(), w.sim_time()
    error_before = w.estimate_error()
    inject_fault()
    w.spin_sim(1.0)
    after = observer_counts(stack)
    samples = w.truth_since(t0)
    return ({k: after.get(k, 0) - before.get(k, 0) for k in after if after.get(k, 0)
             != before.get(k, 0)},
            max(float(np.linalg.norm(s.xy - start)) for s in samples),
            max(s.speed for s in samples), abs(w.estimate_error() - error_before))


def test_08c_a_foreign_zeroed_encoder_sample_between_two_regular_ones_moves_nothing(
        stack: Stack) -> None:
    """The issue's stray: one well-formed sample with every counter at 0 from a second
    publisher, 2 ms after a regular one (before the next); then the same at the newest
    stamp (a duplicate), 100 s before it and 100 s after it."""
    zero = encoder_sample((0.0,) * 4)

    def strays() -> None:
        with world_paused(stack) as last_ns:
            for offset_ns in (2_000_000, 0, -100 * NS_PER_S, 100 * NS_PER_S):
                stack.watch.probe.publish_raw(topics.ENCODERS.name, zero(last_ns + offset_ns))

    delta, moved, speed, error_change = stray_effect(stack, strays)
    print(f"\nforeign zeroed encoder sample: {delta}, moved {moved * 1e3:.2f} mm, peak "
          f"speed {speed * 1e3:.1f} mm/s, estimate error changed {error_change * 1e3:.2f} mm")
    assert delta.get("encoders_foreign_publisher", 0) == 2  # +2 ms and +100 s
    assert delta.get("encoders_out_of_order", 0) == 2  # the duplicate and -100 s
    assert moved < AT_REST_M and speed < 0.02 and error_change < 0.002


def replay(stack: Stack, topic: str, age_s: float = 2.0, seconds: float = 1.0) -> int:
    """A second publisher replays ``seconds`` of ``topic`` recorded ``age_s`` ago (the
    sensor's own bytes), at its rate, beside the live stream; returns the samples sent.
    The probe's buffer holds the last 4 s: spin ``age_s`` first."""
    w = stack.watch
    recorded = list(w.probe.sensor_raw[topic])
    newest = recorded[-1][0]
    start = newest - age_s * NS_PER_S
    old = [data for stamp, data in recorded if start < stamp <= start + seconds * NS_PER_S]
    period = 1.0 / 250.0
    next_s = time.monotonic()
    for data in old:
        w.probe.publish_raw(topic, data)
        next_s += period
        w.spin_wall(max(0.0, next_s - time.monotonic()))
    return len(old)


def test_08d_a_second_encoder_publisher_replaying_a_2_s_old_stream_moves_nothing(
        stack: Stack) -> None:
    sent: list[int] = []
    stack.watch.spin_sim(2.0)  # 2 s of /encoders in the probe's buffer
    delta, moved, speed, error_change = stray_effect(
        stack, lambda: sent.append(replay(stack, topics.ENCODERS.name)))
    level, message, values = stack.watch.diagnostic("fusion_observer")
    print(f"\n2 s old /encoders replayed ({sent[0]} samples): {delta}, moved "
          f"{moved * 1e3:.2f} mm, peak speed {speed * 1e3:.1f} mm/s, estimate error changed "
          f"{error_change * 1e3:.2f} mm; observer level {level} '{message}', publishers "
          f"{values['/encoders publishers']}")
    # Every replayed sample is older than the live stream: dropped as out of order. Some
    # may not arrive: the topic is best effort, keep last 5, and the replay doubles its
    # rate (counted: 95.9-100 % of those sent, in cases 8d and 9b).
    assert 0.8 * sent[0] <= delta.get("encoders_out_of_order", 0) <= sent[0]
    assert sent[0] > 200
    assert moved < AT_REST_M and speed < 0.02 and error_change < 0.002
    assert values["/encoders publishers"] == "2" and level >= 1


def test_08_encoder_counter_reset_while_driving_is_re_baselined(stack: Stack) -> None:
    """The hazard: a counter reset drove the robot 0.12-0.78 m. Issue limit: < 10 mm."""
    w = stack.watch
    start = w.position()
    resets_before = int(w.diagnostic("fusion_observer")[2]["encoder_resets"])
    # The goal 0.4 m along +x of the estimate, which the earlier cases leave some mm off
    # the truth (case 07's slip: 3.5-24 mm): a goal in true coordinates would make the
    # true path a diagonal by that much (a fresh clone: 20.6 mm "cross-track" from an
    # estimate 20.5 mm off, of which the reset changed 0.6 mm).
    offset = w.probe.odom[-1][1] - start
    goal = start + np.array([0.4, 0.0])
    reached = len(w.probe.reached)
    t0 = w.sim_time()
    w.probe.send_goal(float(goal[0] + offset[0]), float(goal[1] + offset[1]))
    w.wait_until(lambda: w.position()[0] > start[0] + 0.15, 30.0, "the robot to drive")
    error_before = w.estimate_error()
    w.reset_encoders()
    w.wait_until(lambda: len(w.probe.reached) > reached, 30.0, "the goal")
    w.spin_sim(1.0)
    path = np.array([s.xy for s in w.truth_since(t0)])
    deviation = float(np.max(np.abs(path[:, 1] - start[1])))
    final = float(np.linalg.norm(w.position() - goal))
    # What the reset did to the robot: the robot stops where its estimate says the goal
    # is, so the reset's effect on the true pose is the change of the estimate's error
    # (the earlier cases leave the estimate some millimetres off the truth).
    jump = abs(w.estimate_error() - error_before)
    resets = int(w.diagnostic("fusion_observer")[2]["encoder_resets"]) - resets_before
    print(f"\nreset while driving: {resets} reset(s), cross-track {deviation * 1e3:.2f} mm, "
          f"estimate error {error_before * 1e3:.2f} mm before, changed {jump * 1e3:.2f} mm; "
          f"final error {final * 1e3:.2f} mm")
    assert resets == 1
    assert deviation < 0.010 and jump < 0.010


def imu_sample(gyro: float = 0.0, accel: tuple[float, float] = (0.0, 0.0),
               yaw_quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
               orientation_cov: tuple[float, ...] = (1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4),
               accel_cov: tuple[float, ...] = (1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4),
               ) -> Callable[[int], bytes]:
    good = (1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4)
    return lambda stamp: cdr.encode_imu(cdr.ImuData(
        stamp, "base_link", yaw_quat, orientation_cov, (0.0, 0.0, gyro), good,
        (accel[0], accel[1], 9.81), accel_cov))


def test_09_bad_imu_values_and_covariances_move_nothing(stack: Stack) -> None:
    settle(stack)  # case 08 drove to a goal: the approach may still creep
    w = stack.watch
    before = observer_counts(stack)
    start, t0 = w.position(), w.sim_time()
    yaw_error_before = w.yaw_estimate_error()
    garbage_yaw = (0.0, 0.0, math.sin(1.5), math.cos(1.5))  # 3 rad
    inject(stack, topics.IMU.name, [
        imu_sample(gyro=math.nan),
        imu_sample(accel=(math.inf, 0.0)),
        imu_sample(yaw_quat=garbage_yaw, orientation_cov=(-1.0,) + (0.0,) * 8),
        imu_sample(accel=(100.0, 0.0), accel_cov=(1e-4, 0, 0, 0, -1.0, 0, 0, 0, 1e-4)),
    ])
    w.spin_sim(1.0)
    after = observer_counts(stack)
    delta = {k: after.get(k, 0) - before.get(k, 0) for k in after}
    moved = max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))
    yaw_error = w.yaw_estimate_error()
    yaw_change = abs(yaw_error - yaw_error_before)
    print(f"\nimu: {delta}, moved {moved * 1e3:.2f} mm, yaw estimate error "
          f"{yaw_error_before * 1e3:.2f} -> {yaw_error * 1e3:.2f} mrad")
    assert delta.get("imu_non_finite", 0) == 2
    # the other two are well formed but the probe's: a second publisher's (before the
    # publisher rule they were used without the marked field, imu_field_ignored)
    assert delta.get("imu_foreign_publisher", 0) == 2
    assert moved < AT_REST_M
    # The garbage yaw, used, would move the estimate by 96 mrad (YawBiasFilter with the
    # shipped variances, fed it after 10 s at rest: a gain of 0.03 on 3 rad). At rest the
    # estimate's own error drifts too: over 1 s, by up to 4.8 mrad (p99) and 5.6 (max) in
    # a bench bag's still start. The bound was 2 mrad, inside that drift (a fresh clone
    # measured 2.04 on |error|); 10 mrad is twice the drift and a ninth of the effect.
    assert yaw_change < 0.010


def test_09b_a_foreign_imu_sample_and_a_2_s_old_imu_replay_move_nothing(
        stack: Stack) -> None:
    """The same as cases 8c and 8d for /imu: one zeroed sample (all fields 0, a yaw of 0
    however the robot stands) 2 ms after a regular one, then a 2 s old replay."""
    zero = imu_sample(accel=(0.0, 0.0), yaw_quat=(0.0, 0.0, 0.0, 1.0))
    sent: list[int] = []

    def strays() -> None:
        with world_paused(stack) as last_ns:
            stack.watch.probe.publish_raw(topics.IMU.name, zero(last_ns + 2_000_000))
        sent.append(replay(stack, topics.IMU.name))

    w = stack.watch
    w.spin_sim(2.0)  # 2 s of /imu in the probe's buffer
    yaw_before = w.yaw_estimate_error()
    delta, moved, speed, error_change = stray_effect(stack, strays)
    yaw_change = abs(w.yaw_estimate_error() - yaw_before)
    level, _, values = w.diagnostic("fusion_observer")
    print(f"\nforeign /imu sample and a 2 s old replay ({sent[0]} samples): {delta}, moved "
          f"{moved * 1e3:.2f} mm, peak speed {speed * 1e3:.1f} mm/s, estimate error changed "
          f"{error_change * 1e3:.2f} mm, yaw error {yaw_change * 1e3:.2f} mrad; observer "
          f"level {level}, publishers {values['/imu publishers']}")
    assert delta.get("imu_foreign_publisher", 0) == 1
    assert 0.8 * sent[0] <= delta.get("imu_out_of_order", 0) <= sent[0]  # as case 8d
    assert sent[0] > 200
    assert moved < AT_REST_M and speed < 0.02 and error_change < 0.002
    assert yaw_change < 0.010  # case 9's bound (the drift at rest)
    assert values["/imu publishers"] == "2" and level >= 1


def test_10_out_of_order_sensor_stamps_are_dropped(stack: Stack) -> None:
    settle(stack)
    w = stack.watch
    before = observer_counts(stack)
    start, t0 = w.position(), w.sim_time()
    with world_paused(stack) as last_ns:
        w.probe.publish_raw(topics.ENCODERS.name,
                            encoder_sample((0.0,) * 4)(last_ns - 100_000_000))
        w.probe.publish_raw(topics.IMU.name, imu_sample(gyro=1.0)(last_ns - 100_000_000))
    after = observer_counts(stack)
    delta = {k: after.get(k, 0) - before.get(k, 0) for k in after}
    moved = max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))
    print(f"\nout of order: {delta}, moved {moved * 1e3:.2f} mm")
    assert delta.get("encoders_out_of_order", 0) == 1
    assert delta.get("imu_out_of_order", 0) == 1
    assert moved < AT_REST_M


# -- /clock faults ----------------------------------------------------------------------
def no_lurch(stack: Stack, offsets_ns: list[int], seconds: float = 1.5) -> tuple[float, float]:
    """Once settled, inject /clock stamps ``offsets_ns`` from the current sim time; returns
    (largest true speed m/s, displacement m) meanwhile."""
    settle(stack)
    w = stack.watch
    start, t0 = w.position(), w.sim_time()
    now = stamp_ns(w)
    n_cmds = len(w.probe.wheel_cmds)
    for offset in offsets_ns:
        w.probe.publish_raw(topics.CLOCK.name, cdr.encode_clock(now + offset))
        w.spin_wall(0.01)
    w.spin_sim(seconds)
    samples = w.truth_since(t0)
    commands = np.array([c for _, c in w.probe.wheel_cmds[n_cmds:]])
    assert commands.size > 0 and np.all(np.isfinite(commands)), "NaN in /wheel_cmd"
    return (max(s.speed for s in samples),
            max(float(np.linalg.norm(s.xy - start)) for s in samples))


def test_12_clock_jumping_back_causes_no_lurch(stack: Stack) -> None:
    speed, moved = no_lurch(stack, [-5 * 10**9, -5 * 10**9 + 20_000_000])
    print(f"\nclock back: peak speed {speed * 1e3:.1f} mm/s, moved {moved * 1e3:.2f} mm")
    assert speed < 0.02 and moved < AT_REST_M


def test_13_clock_jumping_forward_causes_no_lurch(stack: Stack) -> None:
    speed, moved = no_lurch(stack, [30 * 10**9, 30 * 10**9 + 20_000_000])
    print(f"\nclock forward: peak speed {speed * 1e3:.1f} mm/s, moved {moved * 1e3:.2f} mm")
    assert speed < 0.02 and moved < AT_REST_M


def test_16_repeated_clock_stamp_causes_no_lurch(stack: Stack) -> None:
    speed, moved = no_lurch(stack, [0] * 10)
    print(f"\nrepeated clock: peak speed {speed * 1e3:.1f} mm/s, moved {moved * 1e3:.2f} mm")
    assert speed < 0.02 and moved < AT_REST_M


def test_14_clock_stalling_then_resuming_causes_no_lurch(stack: Stack) -> None:
    """The plant (the clock's source) stops for 2 s of wall time (SIGSTOP), then goes on."""
    settle(stack)
    w = stack.watch
    start, t0 = w.position(), w.sim_time()
    plant = stack.group.procs["plant"]
    plant.send_signal(signal.SIGSTOP)
    try:
        end = time.monotonic() + 2.0
        w.wait_until(lambda: time.monotonic() > end, 3.0, "the stall")
    finally:
        plant.send_signal(signal.SIGCONT)
    level, message, _ = w.diagnostic("acceleration_loop")
    w.spin_sim(1.5)
    samples = w.truth_since(t0)
    speed = max(s.speed for s in samples)
    moved = max(float(np.linalg.norm(s.xy - start)) for s in samples)
    print(f"\nclock stall: peak speed {speed * 1e3:.1f} mm/s, moved {moved * 1e3:.2f} mm; "
          f"acceleration_loop said '{message}' (level {level})")
    # On resuming, the free-running plant takes one catch-up batch (25 steps, 50 ms of
    # sim time) on the last command before the loops see the new time: measured peak
    # 35 mm/s, 1.7 mm moved. A lurch would be the loops acting on the 2 s gap.
    assert speed < 0.05 and moved < AT_REST_M


# -- goals ------------------------------------------------------------------------------
def test_17_invalid_goals_are_rejected_and_nothing_moves(stack: Stack) -> None:
    settle(stack)
    w = stack.watch
    start, t0 = w.position(), w.sim_time()
    w.probe.send_goal(math.nan, 1.0)
    w.probe.send_goal(50.0, 0.0)  # outside the +-10 m workspace
    w.probe.send_goal(0.5, 0.5, frame="map")
    w.probe.send_path([(0.5, 0.5), (0.5, math.inf)])
    w.spin_sim(1.5)
    moved = max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))
    log = (stack.tmp / "position_loop.log").read_text()
    print(f"\ninvalid goals: moved {moved * 1e3:.2f} mm")
    assert moved < AT_REST_M
    assert "non-finite" in log and "outside the workspace" in log and "'map'" in log
    assert "/goal_path rejected" in log


def braking_distance(speed: float) -> float:
    return speed**2 / (2.0 * CONFIGURED_DECEL)


def drive_to_speed(stack: Stack, dx: float) -> tuple[np.ndarray, float]:
    """Send a goal dx ahead; wait for cruise speed; returns (position, speed) then."""
    w = stack.watch
    goal = w.position() + np.array([dx, 0.0])
    w.probe.send_goal(float(goal[0]), float(goal[1]))
    w.wait_until(lambda: w.probe.truth[-1].speed > 0.38, 30.0, "cruise speed")
    return w.position(), w.probe.truth[-1].speed


def run_on(stack: Stack, since: float, origin: np.ndarray, direction: np.ndarray) -> float:
    return max(float((s.xy - origin) @ direction) for s in stack.watch.truth_since(since))


def test_19_pre_emption_stops_within_the_braking_distance(stack: Stack) -> None:
    w = stack.watch
    t0 = w.sim_time()
    at, speed = drive_to_speed(stack, 1.0)
    behind = at - np.array([0.3, 0.0])
    w.probe.send_path([(float(behind[0]), float(behind[1]))])
    w.wait_until(lambda: w.position()[0] < behind[0] + 0.05, 30.0, "the new goal")
    distance = run_on(stack, t0, at, np.array([1.0, 0.0]))
    limit = 1.1 * braking_distance(speed)
    print(f"\npre-emption at {speed:.3f} m/s: ran on {distance * 1e3:.1f} mm "
          f"(braking distance {braking_distance(speed) * 1e3:.1f} mm, limit {limit * 1e3:.1f})")
    assert distance <= limit
    w.wait_until(lambda: w.probe.truth[-1].speed < 0.01, 30.0, "rest")


def test_19_cancel_stops_within_the_braking_distance_and_holds_there(stack: Stack) -> None:
    w = stack.watch
    t0 = w.sim_time()
    at, speed = drive_to_speed(stack, 1.0)
    w.probe.send_path([])
    w.wait_until(lambda: w.probe.truth[-1].speed < 0.005, 30.0, "rest")
    rest = w.position()
    distance = run_on(stack, t0, at, np.array([1.0, 0.0]))
    drift = still(stack, 3.0)
    limit = 1.1 * braking_distance(speed)
    print(f"\ncancel at {speed:.3f} m/s: ran on {distance * 1e3:.1f} mm (limit "
          f"{limit * 1e3:.1f}); then moved {drift * 1e3:.2f} mm in 3 s; rest at {rest}")
    assert distance <= limit
    assert drift < NO_DRIVE_BACK_M  # holds where it came to rest: no drive back


def test_20_goal_at_the_tolerance_edge_is_reached_once_without_flapping(stack: Stack) -> None:
    w = stack.watch
    # the announce threshold: the shipped reach_fraction (0.4) of the tolerance
    edge = PositionLoopConfig.from_params({}).reach_fraction * stack.scenario.tolerance
    start = w.position()
    reached = len(w.probe.reached)
    t0 = w.sim_time()
    # Relative to the estimate: the robot drives its estimate, which the earlier cases
    # have left some millimetres off the truth.
    estimate = w.probe.odom[-1][1]
    w.probe.send_goal(float(estimate[0] + edge), float(estimate[1]))
    w.spin_sim(4.0)
    announced = len(w.probe.reached) - reached
    moved = max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))
    print(f"\ngoal {edge * 1e3:.1f} mm away: announced {announced}x, moved {moved * 1e3:.2f} mm")
    assert announced == 1
    assert moved < 2 * edge


def test_station_keeping_drifts_less_than_before_while_a_node_starts(stack: Stack) -> None:
    """At rest for 5 s while the recorder starts: the issue measured 10-18 mm of drift
    (the start starved the loops of CPU); this checks it stays under that 10 mm. Station
    keeping holds the estimate, so the true pose slides with the plant's creep at rest
    (docs/plant.md) even on a quiet machine: that drift over 5 s is measured first, for
    comparison. Measured
    0.9-2.6 mm quiet and 0.8-7.7 mm with the recorder starting, while this stack ran under
    SCHED_OTHER with the recorder at normal priority; 1.54 mm as the harness starts them
    (SCHED_BATCH, niceness 10), 8.89 mm with a CPU burner beside it."""
    w = stack.watch

    def drift_over(seconds: float) -> float:
        t0, start = w.sim_time(), w.position()
        w.spin_sim(seconds)
        return max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))

    quiet = drift_over(5.0)
    stack.start("recorder", output=str(stack.tmp / "bag_station"))
    drift = drift_over(5.0)
    stop_recorder(stack, signal.SIGINT)
    print(f"\nstation keeping: {quiet * 1e3:.2f} mm in 5 s quiet, {drift * 1e3:.2f} mm in "
          "5 s with the recorder starting")
    assert drift < 0.010


# -- the recorder on the live stack -----------------------------------------------------
def record(stack: Stack, name: str, seconds: float, **params: Any
           ) -> tuple[Path, float, float]:
    """Record every topic for ``seconds`` of wall time from when the recorder reports every
    publisher matched (what the harness waits for before it sends a goal); returns (bag
    dir, sim time when ready, sim time at the end)."""
    bag = stack.tmp / name
    stack.start("recorder", output=str(bag), **params)
    w = stack.watch

    def matched() -> bool:
        report = w.probe.diagnostics.get("recorder")
        if report is None:
            return False
        counts = {k.removeprefix(PUBLISHERS_KEY): int(v) for k, v in report[2].items()
                  if k.startswith(PUBLISHERS_KEY)}
        return all(counts.get(t, 0) >= w.probe.count_publishers(t)
                   for t in (topics.WHEEL_CMD.name, topics.ACCEL_REF.name))

    w.probe.diagnostics.pop("recorder", None)
    w.wait_until(matched, 30.0, "the recorder to match every publisher")
    ready = w.sim_time()
    w.spin_wall(seconds)
    return bag, ready, w.sim_time()


def stop_recorder(stack: Stack, sig: signal.Signals) -> tuple[int, float]:
    proc = stack.group.procs["recorder"]
    started = time.monotonic()
    proc.send_signal(sig)
    code = proc.wait(timeout=30)
    return code, time.monotonic() - started


def stamps(bag: Path, topic: str) -> np.ndarray:
    with BagReader(bag) as reader:
        return np.array(sorted(cdr.header_stamp_ns(d) for _t, _l, d in reader.raw_messages(
            [topic])))


def wheel_cmd_stamps(stack: Stack) -> list[float]:
    """The stamps (s) of every /wheel_cmd the probe received."""
    return [t for t, _ in stack.watch.probe.wheel_cmds]


def assert_complete(bag: Path, topic: str, published_s: list[float], period_ns: int,
                    since_s: float) -> int:
    """Every message of a single-publisher reliable topic from ``since_s`` (the recorder
    ready) to the last recorded one is in the bag, once: nothing was lost. The reference
    is the probe's own copy of the stream (``published_s``, its stamps), so ticks the
    loaded chain never published (a fresh clone once showed a 104 ms gap in /wheel_cmd)
    are not counted as the recorder's; they are printed. Returns the count."""
    got = stamps(bag, topic)
    got = got[got >= since_s * 1e9]
    assert got.size > 10, (topic, got.size)
    assert np.unique(got).size == got.size, (topic, "duplicates")
    # From the first message recorded after ready, as the 4 ms grid check before did: the
    # recorder reports its side matched, and one /wheel_cmd stamped after that was still
    # missing once (a fresh clone): the writer side matching later might explain it (not
    # checked).
    published = {ns for ns in (round(t * 1e9) for t in published_s) if got[0] <= ns <= got[-1]}
    missing = sorted(published - set(got.tolist()))
    assert not missing, (topic, len(missing), missing[:5])
    skipped = int(np.sum(np.diff(got) // period_ns - 1))
    if skipped:
        print(f"  {topic}: the stream itself skipped {skipped} ticks (none lost by the recorder)")
    return int(got.size)


def test_22_recorder_sigterm_finishes_a_complete_bag(stack: Stack) -> None:
    bag, ready, _ = record(stack, "bag22", 3.0)
    code, elapsed = stop_recorder(stack, signal.SIGTERM)
    meta = read_metadata(bag)
    wheel = assert_complete(bag, topics.WHEEL_CMD.name, wheel_cmd_stamps(stack), 4_000_000, ready)
    refs = assert_complete(bag, topics.ACCEL_REF.name, stack.watch.probe.accel_ref_stamps,
                           20_000_000, ready)
    print(f"\nrecorder SIGTERM: exit {code} after {elapsed:.2f} s; {meta.message_count} "
          f"messages; /wheel_cmd {wheel} and /cascade/accel_ref {refs}, none missing")
    assert code == 0 and elapsed <= 5.0
    assert meta.message_count == sum(t.message_count for t in meta.topics)


def test_23_recorder_sigkill_then_recover_loses_at_most_the_unflushed_period(
        stack: Stack) -> None:
    bag, ready, killed_sim = record(stack, "bag23", 3.0)
    code, _ = stop_recorder(stack, signal.SIGKILL)
    result = subprocess.run([*CLI, "recover", str(bag)], capture_output=True, text=True,
                            timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    wheel = assert_complete(bag, topics.WHEEL_CMD.name, wheel_cmd_stamps(stack), 4_000_000, ready)
    lost_s = killed_sim - stamps(bag, topics.WHEEL_CMD.name)[-1] / 1e9
    print(f"\nrecorder SIGKILL (exit {code}): recovered {wheel} /wheel_cmd, none lost; the "
          f"last is {lost_s:.2f} s of sim time before the kill (flush period 1 s)")
    # flush_period_s 1.0 of wall time at real time, plus the 20 ms poll
    assert lost_s <= 1.0 + 0.1


def test_24_split_bag_counts_add_up(stack: Stack) -> None:
    bag, ready, _ = record(stack, "bag24", 4.0, max_bag_size=262_144)
    code, _ = stop_recorder(stack, signal.SIGINT)
    meta = read_metadata(bag)
    files = meta.files
    wheel = assert_complete(bag, topics.WHEEL_CMD.name, wheel_cmd_stamps(stack), 4_000_000, ready)
    print(f"\nsplit bag: exit {code}, {len(files)} files of "
          f"{[f.message_count for f in files]} messages, total {meta.message_count}; "
          f"/wheel_cmd {wheel} none lost across the files")
    assert code == 0 and len(files) >= 2
    assert sum(f.message_count for f in files) == meta.message_count
    assert sum(t.message_count for t in meta.topics) == meta.message_count
    assert [f.path for f in files] == [f"bag24_{k}.mcap" for k in range(len(files))]


# -- kills (last: each restarts what it killed) -----------------------------------------
def rest_after(w: Watch, t0: float) -> float:
    """The first ground-truth stamp after ``t0`` at rest (< 1 cm/s), s of sim time.

    Read from the samples, not from when the probe noticed: a probe that was starved of
    CPU takes a backlog at once, and its newest sample can be far past the moment."""
    return next(s.t for s in w.probe.truth if s.t > t0 and s.speed < 0.01)


def kill_while_driving(stack: Stack, node: str, sig: signal.Signals) -> tuple[float, float]:
    """Kill ``node`` at cruise speed; returns (time to zero wheel commands, time to rest),
    both s of sim time from the killed node's last output; restarts the node."""
    w = stack.watch
    drive_to_speed(stack, 1.5)
    stack.group.procs[node].send_signal(sig)
    w.wait_until(lambda: w.probe.truth[-1].speed < 0.01, 30.0, "rest")
    # Its last output marks the kill (within one of its periods: the kill came after).
    last_outputs = {"velocity_loop": w.probe.accel_ref_stamps,
                    "acceleration_loop": [t for t, _ in w.probe.wheel_cmds]}
    killed_at = last_outputs[node][-1]
    rest_at = rest_after(w, killed_at)
    zero_at = next((t for t, c in w.probe.wheel_cmds
                    if t > killed_at and np.all(c == 0.0)), math.inf)
    stack.group.procs[node].wait(timeout=10)
    stack.start(node)
    w.spin_sim(3.0)  # the restarted node takes over; the robot holds its station
    return zero_at - killed_at, rest_at - killed_at


def test_01_upstream_loop_killed_gives_zero_output_then_rest(stack: Stack) -> None:
    zero_s, rest_s = kill_while_driving(stack, "velocity_loop", signal.SIGKILL)
    print(f"\nvelocity_loop killed: /wheel_cmd zero after {zero_s:.3f} s, at rest after "
          f"{rest_s:.3f} s (sim)")
    # The stale timeout; plus one velocity tick, as the probe may miss the killed node's
    # last message; plus one acceleration tick, the first past the timeout on its 4 ms
    # grid. Typically 0.200 s; a fresh clone's make test once measured 0.224 s, that case.
    assert zero_s <= 0.2 + 0.02 + 0.004 + 1e-9
    assert rest_s <= 0.5


def test_21_node_sigkill_gives_a_safe_stop(stack: Stack) -> None:
    """The wheel commander dies: the plant's command timeout (0.2 s) stops the wheels."""
    _, rest_s = kill_while_driving(stack, "acceleration_loop", signal.SIGKILL)
    print(f"\nacceleration_loop SIGKILLed: at rest after {rest_s:.3f} s (sim)")
    assert rest_s <= 0.5


def test_11_sensor_node_killed_gives_a_safe_stop_and_a_truthful_diagnostic(
        stack: Stack) -> None:
    w = stack.watch
    drive_to_speed(stack, 1.5)
    stack.group.procs["encoders"].send_signal(signal.SIGKILL)
    w.wait_until(lambda: w.probe.truth[-1].speed < 0.01, 30.0, "rest")
    # From the last encoder sample: the observer's input ends there.
    killed_at = w.probe.sensor_stamp_ns[topics.ENCODERS.name] / NS_PER_S
    rest_s = rest_after(w, killed_at) - killed_at
    level, message, values = w.diagnostic("fusion_observer", newer_than_s=1.0)
    loop_level, loop_message, _ = w.diagnostic("position_loop")
    print(f"\nencoders killed: at rest after {rest_s:.3f} s; fusion_observer: level {level} "
          f"'{message}'; position_loop: level {loop_level} '{loop_message}'")
    assert rest_s <= 0.5
    assert level == 2 and "encoders" in message and "encoders" in values["stale_sensors"]
    assert loop_level == 2 and "stale" in loop_message



# -- harness runs -----------------------------------------------------------------------
def run_cli(tmp: Path, offset: int, scenario: dict[str, Any], *extra: str
            ) -> tuple[int, str, dict[str, Any] | None]:
    path = tmp / f"{scenario['name']}.yaml"
    path.write_text(yaml.safe_dump(scenario))
    env = dict(os.environ, OMNI_HUMANOID_DOMAIN_ID=str(domain_id()))
    proc = subprocess.run([*CLI, "run", str(path), "--out", str(tmp / "out"), *extra],
                          env=env, capture_output=True, text=True, timeout=300, check=False)
    runs = sorted((tmp / "out").glob(f"{scenario['name']}_*"))
    metrics_path = runs[-1] / "metrics.json" if runs else None
    metrics = (json.loads(metrics_path.read_text())
               if metrics_path is not None and metrics_path.exists() else None)
    return proc.returncode, proc.stdout + proc.stderr, metrics


#: Lockstep harness runs in one process (the same bag as one per node: test_lockstep.py).
LOCKSTEP = ("--lockstep", "--rtf", "0", "--compose")
SHORT = {"goals": [[0.5, 0.25]], "tolerance": 0.01, "seed": 1, "sensor_noise": "default"}


def test_15_clock_slower_than_a_loop_is_reported_and_the_loops_keep_their_rate(
        tmp_path: Path) -> None:
    """/clock at 5 Hz, below the position loop's 10 Hz: the loops still tick on their own
    grids (they wake less often and run the due ticks), and the run reports the rates."""
    code, out, metrics = run_cli(tmp_path, 10, {
        **SHORT, "name": "slow_clock", "timeout": 30.0,
        "params": {"plant": {"clock_rate_hz": 5.0}}}, *LOCKSTEP)
    assert code == 0, out[-2000:]
    assert metrics is not None
    loops = metrics["loops"]
    rates = {n: (v["achieved_rate_hz"], v["missed_ticks"]) for n, v in loops.items()}
    print(f"\n/clock at 5 Hz: achieved rates and missed ticks {rates}")
    for name, loop in loops.items():
        assert loop["achieved_rate_hz"] == pytest.approx(loop["configured_rate_hz"]), name
        assert loop["missed_ticks"] == 0 and loop["duplicate_ticks"] == 0, name


def test_18_goal_unreachable_in_time_exits_1_with_the_reason(tmp_path: Path) -> None:
    code, out, _ = run_cli(tmp_path, 11, {
        **SHORT, "name": "too_far", "goals": [[4.0, 0.0]], "timeout": 3.0}, *LOCKSTEP)
    print(f"\nunreachable in time: exit {code}; " + " / ".join(
        line for line in out.splitlines() if "timeout" in line or "goals reached" in line))
    assert code == 1
    assert "timeout: 3 s of sim time passed" in out and "0/1 goals reached" in out


def test_25_cpu_overload_beside_a_route_reaches_the_goals_and_reports_the_deviation(
        tmp_path: Path) -> None:
    """Free-running at real time with a CPU-bound process beside it (lockstep runs are
    identical under load: test_lockstep.py)."""
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        code, out, metrics = run_cli(tmp_path, 12, {
            **SHORT, "name": "overload", "goals": [[1.0, 0.5], [2.0, 2.0]], "timeout": 60.0})
    finally:
        burner.kill()
        burner.wait()
    assert code == 0, out[-2000:]
    assert metrics is not None
    worst, deviation = metrics["max_final_error_m"], metrics["max_deviation_m"]
    rates = {n: round(v["achieved_rate_hz"], 2) for n, v in metrics["loops"].items()}
    print(f"\nCPU overload: {metrics['reached_count']}/2 goals, worst final error "
          f"{worst * 1e3:.1f} mm, max cross-track {deviation * 1e3:.1f} mm, loop rates {rates}")
    assert metrics["all_reached"]
    assert worst < 0.02  # the route's 2 cm target holds
    # The deviation is the "reported", bounded only as a sanity check: the stack
    # needs about 1.5 cores free-running, the burner leaves it one, and a starved loop
    # zeroes its output (stale inputs) which bends the segment. Measured 2.4-35.7 mm.
    assert deviation < 0.1
