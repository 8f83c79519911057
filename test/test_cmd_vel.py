"""/cmd_vel, /cmd_vel_stamped and /goal_pose on a running cascade stack (docs/design.md#goals).

One stack, free-running at real time (a velocity stream is timed by the wall clock of
whoever sends it, so it cannot be lockstepped), noise-free sensors (the "nothing moves"
cases measure under 1 mm), graded on the plant's ground truth and read from
position_loop's own /diagnostics counts. The cases run in the order of this file and
each starts with the robot at rest.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from fault_support import Watch
from geometry_msgs.msg import PointStamped, PoseStamped, Twist, TwistStamped
from sim_graph_support import domain_id

from omni_humanoid_control.config import PositionLoopConfig, VelocityLoopConfig
from omni_humanoid_ros import topics
from omni_humanoid_tools.harness.processes import ProcessGroup
from omni_humanoid_tools.harness.scenario import load_scenario
from omni_humanoid_tools.harness.stack import node_overrides, node_set, params_files_for

pytestmark = pytest.mark.integration

CONFIG = PositionLoopConfig()
TIMEOUT_S = CONFIG.cmd_vel_timeout_s
A_MAX = CONFIG.max_acceleration[0]
#: The timeout is checked on the position loop's 10 Hz grid: one period of slack.
TICK_S = 1.0 / CONFIG.position_rate_hz
#: The ramp's jerk phase at each end (a / j).
JERK_S = CONFIG.max_acceleration[0] / CONFIG.max_jerk[0]
#: The velocity loop follows its reference's ramp with a lag of about its horizon, then
#: closes the rest exponentially over it: three horizons to below 5 mm/s.
STREAM_HZ = 20.0
#: Within this (m) over a few seconds, a robot holding station is at rest (test_faults.py's
#: bound for the same).
AT_REST_M = 0.003



class Stack:
    """The cascade stack, a probe (``fault_support.Watch``) and publishers of its own."""

    def __init__(self, tmp: Path, controller: str = "cascade") -> None:
        scenario_path = tmp / "cmd_vel.yaml"
        scenario_path.write_text(yaml.safe_dump({
            "name": "cmd_vel", "goals": [[0.1, 0.0]], "tolerance": 0.01, "timeout": 60.0,
            "seed": 3, "sensor_noise": "none", "controller": controller}))
        scenario = load_scenario(scenario_path)
        self.controller_node = "pid_baseline" if controller == "pid" else "position_loop"
        self.dom = str(domain_id())
        env = dict(os.environ, ROS_DOMAIN_ID=self.dom, PYTHONUNBUFFERED="1",
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self.group = ProcessGroup(env, tmp)
        overrides = node_overrides(scenario, tmp / "unused_bag", 1.0)
        for name in node_set(controller):
            if name != "recorder":
                self.group.start(name, params_files_for(name, overrides.get(name, {}), tmp))
        self.watch = Watch(int(self.dom))
        probe = self.watch.probe
        self.pubs: dict[str, Any] = {t.name: probe.publisher(t) for t in (
            topics.CMD_VEL, topics.CMD_VEL_STAMPED, topics.GOAL_POSE)}

    def close(self) -> None:
        self.watch.close()
        self.group.stop(list(self.group.procs))
        self.group.close_logs()

    # -- sending ----------------------------------------------------------------------
    def stream(self, seconds: float, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0,
               *, stamped: bool = False, frame: str = "base_link") -> float:
        """Send a twist at STREAM_HZ for ``seconds`` of wall time; the sim time (s) of the
        last one sent."""
        end = time.monotonic() + seconds
        while True:
            if stamped:
                msg = TwistStamped()
                msg.header.frame_id = frame
                twist = msg.twist
            else:
                msg = twist = Twist()
            twist.linear.x, twist.linear.y, twist.angular.z = vx, vy, wz
            self.pubs[(topics.CMD_VEL_STAMPED if stamped else topics.CMD_VEL).name].publish(msg)
            sent = self.watch.sim_time()
            if time.monotonic() >= end:
                return sent
            self.watch.spin_wall(1.0 / STREAM_HZ)

    def send_pose(self, x: float, y: float, yaw: float, *, frame: str = "odom",
                  quaternion: tuple[float, float, float, float] | None = None) -> None:
        msg = PoseStamped()
        msg.header.frame_id = frame
        msg.pose.position.x, msg.pose.position.y = x, y
        q = quaternion or (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = q
        self.pubs[topics.GOAL_POSE.name].publish(msg)

    def send_point(self, x: float, y: float) -> None:
        msg = PointStamped()
        msg.header.frame_id = "odom"
        msg.point.x, msg.point.y = x, y
        self.watch.probe.pubs[topics.GOAL_POINT.name].publish(msg)

    # -- measuring --------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        """The controller's rejection counts (``<topic> <reason>``) from /diagnostics."""
        values = self.watch.diagnostic(self.controller_node)[2]
        return {k: int(v) for k, v in values.items() if k.startswith("/") and v.isdigit()}

    def settle(self, within_m: float = 0.0005, window_s: float = 0.5, quiet: int = 3
               ) -> None:
        """Wait until the robot moved less than ``within_m`` in each of ``quiet`` windows of
        ``window_s`` in a row (one quiet window once passed in the middle of a start
        transient that then moved the robot 9 mm)."""
        run = 0
        for _ in range(40):
            run = run + 1 if self.moved(window_s) < within_m else 0
            if run == quiet:
                return
        raise AssertionError("the robot did not settle")

    def assert_moved_nothing(self, t0: float, start: np.ndarray, what: str) -> None:
        """The largest true displacement from ``start`` since ``t0`` is no more than 0.5 mm
        above a control's, and within AT_REST_M. The control: two stretches of the same sim
        time, station keeping with no command. The plant creeps at rest and station
        keeping answers it (docs/plant.md): 0.1-1.2 mm over such a stretch, so "moves
        nothing" is measured against what the robot does anyway (a fixed 1 mm failed on
        creep alone)."""
        w = self.watch
        moved = max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))
        duration = w.sim_time() - t0
        control = max(self.moved(duration) for _ in range(2))
        print(f"{what}: moved {1000 * moved:.2f} mm; with no command {1000 * control:.2f} mm")
        assert moved < control + 0.0005
        assert moved < AT_REST_M

    def moved(self, seconds: float) -> float:
        """Largest true displacement (m) in the next ``seconds`` of sim time."""
        w = self.watch
        t0, start = w.sim_time(), w.position()
        w.spin_sim(seconds)
        return max(float(np.linalg.norm(s.xy - start)) for s in w.truth_since(t0))


def started(s: Stack) -> Iterator[Stack]:
    """``s`` once it runs, its inputs matched and the robot at rest; closed after."""
    try:
        w = s.watch
        w.wait_until(lambda: w.sim_time() > 2.0 and len(w.probe.odom) > 0
                     and all(p.get_subscription_count() >= 1 for p in s.pubs.values()),
                     90.0, "the stack")
        s.settle()
        yield s
    finally:
        s.close()


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    yield from started(Stack(tmp_path_factory.mktemp("cmd_vel")))


def test_bad_velocity_commands_move_nothing_and_are_counted(stack: Stack) -> None:
    stack.settle()  # the first test of the stack: it may still settle from its start
    before = stack.counts()
    t0, start = stack.watch.sim_time(), stack.watch.position()
    # Short: the plant creeps at rest by about 0.4 mm/s (docs/plant.md, "Creep at rest").
    stack.stream(0.15, vx=math.nan)
    stack.stream(0.15, vy=math.inf)
    stack.stream(0.15, vx=0.2, wz=-math.inf)
    stack.stream(0.15, vx=CONFIG.max_velocity[0] * (1 + CONFIG.cmd_vel_margin) + 0.01)
    stack.stream(0.15, vx=0.1, stamped=True, frame="odom")
    stack.watch.spin_sim(0.6)
    stack.assert_moved_nothing(t0, start, "bad commands")
    after = stack.counts()
    for key in ("/cmd_vel non_finite", "/cmd_vel out_of_range",
                "/cmd_vel_stamped wrong_frame"):
        assert after.get(key, 0) > before.get(key, 0), (key, after)
    assert after["/cmd_vel non_finite"] - before.get("/cmd_vel non_finite", 0) >= 6


def forward_and_stop(stack: Stack, lag_s: float) -> None:
    """0.2 m/s forward for 2 s on /cmd_vel_stamped, then silence: the true speed, the time
    to rest and the run-on (``lag_s``: how long the controller's own loops lag the ramp)."""
    w = stack.watch
    start = w.position()
    t_start = w.sim_time()
    t_last = stack.stream(2.0, vx=0.2, stamped=True)
    # The speed once the ramp (0.2 / 0.8 s, plus the loops' lag) is done: 1 s of truth.
    samples = [s for s in w.truth_since(t_start) if t_last - 1.0 <= s.t <= t_last]
    duration = samples[-1].t - samples[0].t
    speed = float(np.linalg.norm(samples[-1].xy - samples[0].xy)) / duration
    print(f"true speed {speed:.4f} m/s over {duration:.2f} s")
    assert duration > 0.9
    assert speed == pytest.approx(0.2, rel=0.02)
    # Forward in base_link at yaw 0 is +x in odom.
    direction = samples[-1].xy - samples[0].xy
    assert abs(direction[1]) < 0.02 * abs(direction[0])
    w.spin_sim(TIMEOUT_S + 0.2 / A_MAX + 1.5)
    after = w.truth_since(t_last)
    moving = [s.t for s in after if s.speed > 0.005]
    stop_s = (moving[-1] if moving else t_last) - t_last
    coast = float(np.linalg.norm(after[-1].xy - after[0].xy))
    print(f"at rest {stop_s:.3f} s after the last command, {1000 * coast:.1f} mm on")
    assert stop_s <= TIMEOUT_S + TICK_S + 0.2 / A_MAX + JERK_S + 3 * lag_s
    # Distance after the last command: at 0.2 m/s for the timeout and one period, the
    # ramp's braking distance (v^2 / 2a plus its jerk phases, v a / 2j), and the velocity
    # loop's lag behind the ramp (its horizon at 0.2 m/s).
    braking = 0.2**2 / (2 * A_MAX) + 0.2 * JERK_S / 2
    lag = 0.2 * lag_s
    print(f"run-on limit {1000 * (0.2 * (TIMEOUT_S + TICK_S) + braking + lag):.1f} mm")
    assert coast <= 0.2 * (TIMEOUT_S + TICK_S) + braking + lag
    assert coast > 0.2 * TIMEOUT_S * 0.8  # it did coast the timeout at speed
    assert float(np.linalg.norm(after[-1].xy - start)) > 0.4


def test_forward_stream_moves_the_body_at_the_commanded_speed_and_stops_in_time(
        stack: Stack) -> None:
    forward_and_stop(stack, VelocityLoopConfig().horizon_s)


def test_after_the_stream_the_robot_keeps_station_where_it_stopped(stack: Stack) -> None:
    stack.settle()
    assert stack.moved(1.5) < 0.002


def test_goal_pose_with_a_quarter_turn_ends_within_both_tolerances(stack: Stack) -> None:
    w = stack.watch
    x0, y0 = w.position()
    w.probe.reached.clear()
    target = (x0 + 0.3, y0 + 0.2)
    stack.send_pose(*target, math.pi / 2)
    w.wait_until(lambda: bool(w.probe.reached), 30.0, "/goal_reached of the pose")
    assert w.probe.reached[-1] == pytest.approx(target)
    w.spin_sim(1.0)
    end = w.probe.truth[-1]
    print(f"goal_pose: true error {1000 * float(np.linalg.norm(end.xy - np.array(target))):.2f}"
          f" mm, {math.degrees(math.remainder(end.yaw - math.pi / 2, math.tau)):.3f} deg")
    assert float(np.linalg.norm(end.xy - np.array(target))) <= CONFIG.goal_tolerance_m
    assert abs(math.remainder(end.yaw - math.pi / 2, math.tau)) <= CONFIG.heading_tolerance_rad


def test_bad_goal_poses_move_nothing_and_are_counted(stack: Stack) -> None:
    stack.settle()
    before = stack.counts()
    t0, start = stack.watch.sim_time(), stack.watch.position()
    x, y = start
    stack.send_pose(x + 0.3, y, 0.0, quaternion=(0.0, 0.0, 0.0, 1.05))
    stack.send_pose(x + 0.3, y, 0.0, quaternion=(0.0, 0.0, math.nan, 1.0))
    stack.send_pose(x + 0.3, y, 0.0, frame="map")
    stack.watch.spin_sim(0.8)
    stack.assert_moved_nothing(t0, start, "bad goal poses")
    after = stack.counts()
    for key in ("/goal_pose not_normalised", "/goal_pose non_finite",
                "/goal_pose wrong_frame"):
        assert after.get(key, 0) == before.get(key, 0) + 1, (key, after)


def test_cmd_vel_preempts_a_goal_in_the_body_frame_and_goals_wait_for_the_timeout(
        stack: Stack) -> None:
    w = stack.watch
    x0, y0 = w.position()
    before = stack.counts()
    stack.send_point(x0, y0 + 1.0)  # +y in odom: the robot now faces +y
    w.spin_sim(1.5)
    assert w.position()[1] - y0 > 0.1  # under way to the goal
    # Forward in base_link at yaw +90 deg is +y in odom... but the command is to the
    # robot's right (-y in base_link): +x in odom, across the goal's direction.
    t_first = w.sim_time()
    t_last = stack.stream(0.6, vy=-0.15)
    stack.send_point(x0, y0 - 1.0)  # while the stream drives: rejected
    t_last = stack.stream(1.4, vy=-0.15)
    samples = [s for s in w.truth_since(t_first) if t_last - 0.7 <= s.t <= t_last]
    velocity = (samples[-1].xy - samples[0].xy) / (samples[-1].t - samples[0].t)
    print(f"pre-empted: true velocity {velocity.round(4).tolist()} m/s in odom")
    assert velocity[0] == pytest.approx(0.15, rel=0.05)
    assert abs(velocity[1]) < 0.01  # the goal is cancelled: no pull towards it
    after = stack.counts()
    assert after.get("/goal_point cmd_vel_active", 0) == before.get(
        "/goal_point cmd_vel_active", 0) + 1
    # After the stream: at rest where it stopped, neither goal resumed.
    w.spin_sim(TIMEOUT_S + 1.0)
    stopped = w.position()
    held = stack.moved(1.5)
    print(f"after the stream: moved {1000 * held:.2f} mm in 1.5 s")
    assert held < 0.002
    assert float(np.linalg.norm(w.position() - stopped)) < 0.002
    # Once the stream has timed out, a goal takes over again.
    w.probe.reached.clear()
    stack.send_point(stopped[0] - 0.2, stopped[1])
    w.wait_until(lambda: bool(w.probe.reached), 20.0, "the goal after the stream")
    w.spin_sim(0.5)
    assert float(np.linalg.norm(w.position() - (stopped[0] - 0.2, stopped[1]))) <= 0.01
