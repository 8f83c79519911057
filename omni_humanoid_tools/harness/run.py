"""``omni-humanoid run SCENARIO``: the launch-free harness (DESIGN.md, "Harness CLI").

It starts every node as its own process on a fresh ROS_DOMAIN_ID with localhost-only
discovery, waits for the graph, sends the goals on /goal_point, prints progress, stops
every process (SIGINT, then SIGTERM after 5 s, then SIGKILL after 5 s more) and
analyses the bag. Each run leaves ``OUT/<name>_<UTC stamp>/``: the rosbag2 bag
(metadata.yaml and the .mcap), metrics.json, figures/ and logs/ (one file per node).
"""

from __future__ import annotations

import contextlib
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import IO, Any

import yaml

from omni_humanoid_tools.harness.scenario import Scenario

DISTRIBUTION = "omni_humanoid"
#: Default plant real-time factor of a run. On two cores the whole stack with the
#: recorder needs about 1.9 cores at real time, and processes then stall for 100-230 ms
#: of sim time; at 0.8 the stalls stayed within about 110 ms (README, "Timing").
DEFAULT_RTF = 0.8
#: Seconds each stop signal is given before the next one (SIGINT -> SIGTERM -> SIGKILL).
STOP_GRACE_S = 5.0
GRAPH_TIMEOUT_S = 90.0
#: The recorder runs at a lower CPU priority: on two cores the whole stack is close to
#: saturating them, and the recorder can absorb delays in its queues; the loops cannot.
RECORDER_NICENESS = 10


class RunError(RuntimeError):
    """The run could not start or lost a node; the message says which."""


@dataclass(frozen=True)
class RunResult:
    """What a run produced."""

    output_dir: Path
    goals_total: int
    goals_reached: int
    sim_time_s: float
    wall_time_s: float

    @property
    def ok(self) -> bool:
        """True if every goal was reached."""
        return self.goals_reached == self.goals_total


def node_module(executable: str) -> str:
    """The module behind a console script of this package (setup.py is the only list)."""
    for entry in metadata.distribution(DISTRIBUTION).entry_points:
        if entry.group == "console_scripts" and entry.name == executable:
            return entry.value.split(":", 1)[0]
    raise RunError(f"no executable {executable!r} in the {DISTRIBUTION} package")


def config_dir() -> Path:
    """The directory of the shipped parameter files (robot.yaml's directory)."""
    from omni_humanoid_control.core.robot_config import default_robot_config_path

    return default_robot_config_path().parent


def node_set(controller: str) -> list[str]:
    """Executables to start, in start order (the recorder is started separately first)."""
    common = ["plant", "encoders", "imu", "fusion_observer"]
    if controller == "pid":
        return [*common, "pid_baseline", "arm_controller"]
    return [*common, "position_loop", "velocity_loop", "acceleration_loop", "arm_controller"]


def node_overrides(scenario: Scenario, bag_dir: Path, rtf: float) -> dict[str, dict[str, Any]]:
    """Per-node parameters the scenario sets, before its own ``params`` overrides."""
    pose = list(scenario.initial_pose)
    overrides: dict[str, dict[str, Any]] = {
        "plant": {"initial_pose": pose, "rtf": rtf},
        "fusion_observer": {"initial_pose": pose},
        "encoders": {"seed": scenario.seed},
        "imu": {"seed": scenario.seed + 1},
        "position_loop": {"goal_tolerance_m": scenario.tolerance},
        "pid_baseline": {"goal_tolerance_m": scenario.tolerance},
        "recorder": {"output": str(bag_dir), "controller": scenario.controller,
                     "scenario": scenario.name},
    }
    if scenario.sensor_noise == "none":
        overrides["encoders"]["noise_free"] = True
        overrides["imu"]["noise_free"] = True
    for node, params in scenario.params.items():
        overrides.setdefault(node, {}).update(params)
    return overrides


class ProcessGroup:
    """Child processes of one run, each in its own session, with logs to files."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: list[IO[bytes]] = []

    def start(self, executable: str, params_files: list[Path], *, niceness: int = 0) -> None:
        """Start ``executable`` with ``--ros-args --params-file ...``.

        ``niceness`` > 0 lowers its CPU priority (the recorder: it buffers, the loops
        cannot wait).
        """
        cmd = [sys.executable, "-m", node_module(executable), "--ros-args"]
        for path in params_files:
            cmd += ["--params-file", str(path)]
        log = (self.log_dir / f"{executable}.log").open("wb")
        self._logs.append(log)
        proc = subprocess.Popen(
            cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        if niceness:
            os.setpriority(os.PRIO_PROCESS, proc.pid, niceness)
        self.procs[executable] = proc

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time (user + system) each live process has used so far; Linux only."""
        ticks = os.sysconf("SC_CLK_TCK")
        usage: dict[str, float] = {}
        for name, proc in self.procs.items():
            try:
                fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            usage[name] = (int(fields[11]) + int(fields[12])) / ticks
        return usage

    def dead(self) -> dict[str, int]:
        """Processes that have exited, with their exit codes."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self, names: list[str]) -> dict[str, str]:
        """Stop ``names`` together: SIGINT, SIGTERM after 5 s, SIGKILL after 5 s more.

        Returns how each process ended ('exited N', 'SIGTERM', 'SIGKILL').
        """
        outcome: dict[str, str] = {}
        pending = {n: self.procs[n] for n in names if n in self.procs}
        for sig, label in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM"),
                           (signal.SIGKILL, "SIGKILL")):
            for name, proc in list(pending.items()):
                if proc.poll() is not None:
                    outcome[name] = f"exited {proc.returncode}"
                    del pending[name]
                    continue
                _signal_group(proc, sig)
            deadline = time.monotonic() + STOP_GRACE_S
            while pending and time.monotonic() < deadline:
                for name, proc in list(pending.items()):
                    if proc.poll() is not None:
                        outcome[name] = f"{label}, exit {proc.returncode}"
                        del pending[name]
                time.sleep(0.05)
            if not pending:
                break
        for name, proc in pending.items():  # only after SIGKILL's grace: report it
            outcome[name] = f"still running after SIGKILL (pid {proc.pid})"
        return outcome

    def close_logs(self) -> None:
        """Close every log file."""
        for log in self._logs:
            log.close()


def _signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def write_params(path: Path, node: str, params: dict[str, Any]) -> Path:
    """A ROS 2 parameter file holding ``params`` for ``node``."""
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}, sort_keys=True))
    return path


def params_files_for(node: str, overrides: dict[str, Any], work: Path) -> list[Path]:
    """The shipped config files that name ``node`` (or ``/**``), then the run's overrides."""
    files = []
    for path in sorted(config_dir().glob("*.yaml")):
        if path.name == "robot.yaml":
            continue
        data = yaml.safe_load(path.read_text()) or {}
        if isinstance(data, dict) and (node in data or "/**" in data):
            files.append(path)
    if overrides:
        files.append(write_params(work / f"{node}.params.yaml", node, overrides))
    return files


def fresh_domain_id() -> int:
    """A ROS_DOMAIN_ID for this run (OMNI_HUMANOID_DOMAIN_ID overrides)."""
    forced = os.environ.get("OMNI_HUMANOID_DOMAIN_ID")
    if forced:
        return int(forced)
    return random.Random(os.getpid() ^ time.time_ns()).randint(1, 200)


def run_scenario(
    scenario: Scenario,
    out_dir: Path,
    *,
    rtf: float = DEFAULT_RTF,
    progress: Callable[[str], None] = print,
    analyze: bool = True,
) -> RunResult:
    """Run one scenario end to end; see the module docstring.

    Raises:
        RunError: the graph did not come up, or a node died during the run.
    """
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    bag_dir = out_dir / f"{scenario.name}_{scenario.controller}_{stamp}"
    out_dir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="omni_humanoid_run_"))
    log_dir = work / "logs"
    log_dir.mkdir()
    domain = fresh_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    # The harness's own node: localhost discovery too (read at rclpy.init).
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    overrides = node_overrides(scenario, bag_dir, rtf)
    group = ProcessGroup(env, log_dir)
    nodes = node_set(scenario.controller)
    progress(f"run {scenario.name} ({scenario.controller}) on ROS_DOMAIN_ID={domain}: "
             f"{len(scenario.goals)} goals, output {bag_dir}")
    wall0 = time.monotonic()
    from omni_humanoid_tools.harness.monitor import RunMonitor

    monitor = RunMonitor(domain)
    reached = 0
    sim_time = 0.0
    stop = _StopRequest()
    previous_handlers = {sig: signal.signal(sig, stop.handle)
                         for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        group.start("recorder", params_files_for("recorder", overrides["recorder"], work),
                    niceness=RECORDER_NICENESS)
        for name in nodes:
            group.start(name, params_files_for(name, overrides.get(name, {}), work))
        monitor.wait_for_graph(group, GRAPH_TIMEOUT_S, stop.check)
        progress(f"graph up after {time.monotonic() - wall0:.1f} s; sending goals")
        monitor.send_goals(scenario.goals)
        sim_start = monitor.sim_time_s
        wall_start = time.monotonic()
        last_print = 0.0
        while True:
            monitor.spin_once(0.05)
            stop.check()
            reached = monitor.reached_count
            sim_time = monitor.sim_time_s - sim_start
            now = time.monotonic()
            if now - last_print >= 1.0 or reached == len(scenario.goals):
                rtf_now = sim_time / max(now - wall_start, 1e-9)
                progress(f"goal {min(reached + 1, len(scenario.goals))}/{len(scenario.goals)}"
                         f"  reached {reached}  sim {sim_time:6.1f} s  rtf {rtf_now:4.2f}")
                last_print = now
            if reached == len(scenario.goals):
                break
            if sim_time > scenario.timeout:
                progress(f"timeout: {scenario.timeout:g} s of sim time passed")
                break
            dead = group.dead()
            if dead:
                raise RunError(f"node(s) exited during the run: {dead}; see {bag_dir}/logs")
        # Let the recorder catch the last messages (e.g. the final /goal_reached).
        monitor.spin_for(0.5)
        cpu = group.cpu_seconds()
        busy = time.monotonic() - wall0
        progress("CPU per node (share of one core over the run): " + ", ".join(
            f"{n} {c / busy:.0%}" for n, c in sorted(cpu.items(), key=lambda kv: -kv[1])))
    except KeyboardInterrupt:
        progress("interrupted: stopping every node")
    finally:
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
        monitor.close()
        outcome = group.stop(nodes)
        outcome.update(group.stop(["recorder"]))
        group.close_logs()
        progress("stopped: " + ", ".join(f"{n} ({o})" for n, o in outcome.items()))
        if bag_dir.is_dir():
            shutil.copytree(log_dir, bag_dir / "logs", dirs_exist_ok=True)
        shutil.rmtree(work, ignore_errors=True)
    wall = time.monotonic() - wall0
    result = RunResult(bag_dir, len(scenario.goals), reached, sim_time, wall)
    progress(f"{reached}/{len(scenario.goals)} goals reached in {sim_time:.1f} s sim "
             f"({wall:.1f} s wall)")
    if analyze:
        from omni_humanoid_tools.analysis.run_data import analyze as analyze_bag
        from omni_humanoid_tools.analysis.run_data import format_metrics
        from omni_humanoid_tools.errors import BagInputError

        try:
            metrics = analyze_bag(bag_dir)
        except BagInputError as exc:  # e.g. interrupted before the plant published
            progress(f"no analysis: {exc}")
        else:
            progress(format_metrics(metrics))
            progress(f"bag, metrics.json and figures/ in {bag_dir}")
    return result


class _StopRequest:
    """SIGINT or SIGTERM during a run: raised as KeyboardInterrupt, and remembered.

    The handler raises wherever the main thread is. If that is inside an rclpy callback
    run by the C++ events executor, the exception can be lost there (seen under load: a
    Ctrl-C that did not stop the run), so the run loops also call :meth:`check`.
    """

    def __init__(self) -> None:
        self.signal: int | None = None

    def handle(self, signum: int, frame: object) -> None:
        self.signal = signum
        raise KeyboardInterrupt

    def check(self) -> None:
        if self.signal is not None:
            raise KeyboardInterrupt
