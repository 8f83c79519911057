"""``omni-humanoid run SCENARIO``: the launch-free harness (docs/design.md#command-line).

It starts every node as its own process on a fresh ROS_DOMAIN_ID with localhost-only
discovery, waits for the graph, sends the goals on /goal_point (in lockstep as one
/goal_path), prints progress, stops every process (SIGINT, then SIGTERM after 5 s, then
SIGKILL after 5 s more) and
analyses the bag. Each run leaves ``OUT/<name>_<controller>_<UTC stamp>/``: the rosbag2
bag (metadata.yaml and the .mcap), params.yaml (every node's parameters as the run set
them), metrics.json, figures/ and logs/ (one file per node). With ``--foxglove [PORT]``
the foxglove_bridge runs beside the stack (README "View it live"), outside the lockstep
gate and at a lower CPU priority, so the run's metrics do not change.
"""

from __future__ import annotations

import fcntl
import os
import random
import shutil
import signal
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from omni_humanoid_core.robot_config import default_robot_config_path
from omni_humanoid_ros.scheduling import SCHED_POLICIES, SCHED_POLICY_ENV
from omni_humanoid_tools.analysis.report import analyze as analyze_bag
from omni_humanoid_tools.analysis.report import format_metrics
from omni_humanoid_tools.analysis.run_data import RUN_PARAMS_FILE
from omni_humanoid_tools.errors import BagInputError, RunError
from omni_humanoid_tools.harness.monitor import RunMonitor
from omni_humanoid_tools.harness.processes import ProcessGroup
from omni_humanoid_tools.harness.scenario import DEFAULT_RTF, DEFAULT_SCHED_POLICY, Scenario
from omni_humanoid_tools.harness.stack import (
    node_overrides,
    node_set,
    params_files_for,
    params_files_for_nodes,
    write_params_record,
)

GRAPH_TIMEOUT_S = 90.0
#: Wall time the harness waits for the recorder to write the last /goal_reached (s).
RECORDER_CATCH_UP_S = 10.0
#: Wall time without sim time advancing after which a run is given up (s).
STALL_TIMEOUT_S = 30.0
#: Free-running, the recorder runs at a lower CPU priority: on two cores the whole stack
#: is close to saturating them, and the recorder can absorb delays in its queues; the
#: loops cannot. Not in lockstep, where the loops wait for each other whatever the load
#: and the stack takes every core it is given: at niceness 10, two lockstep runs at once
#: (`sweep`'s default) starved the recorder for up to 0.14 s (0.7 s with a third beside
#: them), and 15 of the 60 runs of a sweep lost ground-truth samples (1-41 of them); at
#: normal priority 6 still did (the sweep notes of the README at commit 04fb943).
RECORDER_NICENESS = 10
#: The foxglove_bridge's name and CPU priority: a viewer, it may lag but never the loops.
BRIDGE = "foxglove_bridge"
BRIDGE_NICENESS = 10

#: The ROS_DOMAIN_IDs a run may take (FastDDS allows at most 232).
DOMAIN_IDS = range(1, 201)
#: One lock file per domain id: a run holds its domain's lock (:func:`fresh_domain_id`).
DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "omni_humanoid_domains"
#: The domains this process holds: id -> the locked file descriptor.
_RESERVED: dict[int, int] = {}

Progress = Callable[[str], None]

#: What the harness sets in every node's environment and its own: DDS discovery stays on
#: this machine whatever the user's shell says (docs/security.md).
DISCOVERY_RANGE = "LOCALHOST"
#: Dropped from that environment: the unicast peers a node would reach on other hosts
#: even with a LOCALHOST range (ROS 2's "Improved Dynamic Discovery"), and the
#: deprecated switch that the range replaces.
DROPPED_DISCOVERY_VARIABLES = ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY")
#: The variable Fast DDS (2.x, Jazzy's) reads its default participant profile from.
DDS_PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"


def dds_profile() -> Path:
    """config/fastdds_profile.xml (beside robot.yaml): longer initial discovery
    announcements, so that runs started at once find their peers without waiting for the
    next periodic announcement (the file says what it measured)."""
    return default_robot_config_path().parent / "fastdds_profile.xml"


def node_environment(domain: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of a run's node processes: ``base`` (default ``os.environ``) on
    ``domain``, with localhost-only discovery (:data:`DISCOVERY_RANGE`, replacing any
    range the user set), without :data:`DROPPED_DISCOVERY_VARIABLES`, and with the
    package's Fast DDS profile (:func:`dds_profile`) unless the user names one.

    Example:
        >>> env = node_environment(7, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
        ...                            "ROS_STATIC_PEERS": "192.168.0.1", "HOME": "/root"})
        >>> env.pop("FASTRTPS_DEFAULT_PROFILES_FILE") == str(dds_profile())
        True
        >>> sorted(env.items())  # doctest: +NORMALIZE_WHITESPACE
        [('HOME', '/root'), ('PYTHONUNBUFFERED', '1'),
         ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'), ('ROS_DOMAIN_ID', '7')]
    """
    env = dict(os.environ if base is None else base)
    for name in DROPPED_DISCOVERY_VARIABLES:
        env.pop(name, None)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE=DISCOVERY_RANGE,
               PYTHONUNBUFFERED="1")
    env.setdefault(DDS_PROFILE_VARIABLE, str(dds_profile()))
    return env


def keep_own_discovery_local() -> None:
    """The same for the harness's own node (rclpy reads them at ``rclpy.init``)."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = DISCOVERY_RANGE
    for name in DROPPED_DISCOVERY_VARIABLES:
        os.environ.pop(name, None)
    os.environ.setdefault(DDS_PROFILE_VARIABLE, str(dds_profile()))


@dataclass(frozen=True)
class RouteTiming:
    """The route, from the goals sent to the last goal reached (or the timeout).

    Attributes:
        wall_s, sim_s: its length in wall and in sim time, s.
        cpu_s: CPU time (user + system) each process used in it, s; ``harness`` is this
            process.
    """

    wall_s: float
    sim_s: float
    cpu_s: dict[str, float]
    sim_start_s: float = 0.0


@dataclass(frozen=True)
class RunResult:
    """What a run produced."""

    output_dir: Path
    goals_total: int
    goals_reached: int
    sim_time_s: float
    wall_time_s: float
    route: RouteTiming | None = None

    @property
    def ok(self) -> bool:
        """True if every goal was reached."""
        return self.goals_reached == self.goals_total


def domains_in_use() -> set[int]:
    """The domain ids that other processes' environments name, as ``ROS_DOMAIN_ID`` or
    ``OMNI_HUMANOID_DOMAIN_ID`` (graphs started without this harness, e.g. by the tests)."""
    names = (b"ROS_DOMAIN_ID=", b"OMNI_HUMANOID_DOMAIN_ID=")
    busy: set[int] = set()
    try:
        entries = list(Path("/proc").iterdir())
    except OSError:
        return busy
    for entry in entries:
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
        except OSError:  # gone, or another user's
            continue
        for item in environ:
            if item.startswith(names) and item.partition(b"=")[2].isdigit():
                busy.add(int(item.partition(b"=")[2]))
    return busy


def fresh_domain_id(candidates: Sequence[int] = DOMAIN_IDS,
                    lock_dir: Path = DOMAIN_LOCK_DIR) -> int:
    """A ROS_DOMAIN_ID for this run that no other run has (OMNI_HUMANOID_DOMAIN_ID overrides).

    The candidates are tried in a random order. A domain is taken with an exclusive lock on
    its file in ``lock_dir``, held until this process exits (the run's nodes do not outlive
    it), so runs started at the same moment (``sweep --jobs``) never share one; domains
    that :func:`domains_in_use` names are skipped.

    Raises:
        RunError: every candidate is taken.
    """
    forced = os.environ.get("OMNI_HUMANOID_DOMAIN_ID")
    if forced:
        return int(forced)
    busy = domains_in_use() | set(_RESERVED)
    order = [d for d in candidates if d not in busy]
    random.Random(os.getpid() ^ time.time_ns()).shuffle(order)
    lock_dir.mkdir(parents=True, exist_ok=True)
    for domain in order:
        try:
            fd = os.open(lock_dir / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:  # e.g. another user's lock file
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _RESERVED[domain] = fd
        return domain
    raise RunError(f"no free ROS_DOMAIN_ID among {len(candidates)} candidates "
                   f"(locks in {lock_dir}); set OMNI_HUMANOID_DOMAIN_ID")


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


def _cpu_now(group: ProcessGroup) -> dict[str, float]:
    return {**group.cpu_seconds(), "harness": time.process_time()}


def _drive_route(scenario: Scenario, monitor: RunMonitor, group: ProcessGroup,
                 stop: _StopRequest, progress: Progress, bag_dir: Path
                 ) -> tuple[int, RouteTiming]:
    """Send the goals and wait for them, printing progress; returns (reached, timing)."""
    cpu_start = _cpu_now(group)
    monitor.send_goals(scenario.goals)
    total = len(scenario.goals)
    sim_start, wall_start = monitor.sim_time_s, time.monotonic()

    def timing() -> RouteTiming:
        cpu = _cpu_now(group)
        # In lockstep the route ends at the plant's end (its /clock may not be here yet).
        sim_end = monitor.plant_end_s if monitor.plant_end_s is not None else monitor.sim_time_s
        return RouteTiming(time.monotonic() - wall_start, sim_end - sim_start,
                           {n: cpu[n] - cpu_start[n] for n in cpu if n in cpu_start},
                           sim_start)

    last_print = 0.0
    last_advance = (sim_start, wall_start)
    while True:
        monitor.spin_once(0.05)
        stop.check()
        reached, sim_time = monitor.reached_count, monitor.sim_time_s - sim_start
        now = time.monotonic()
        if monitor.sim_time_s > last_advance[0]:
            last_advance = (monitor.sim_time_s, now)
        elif now - last_advance[1] > STALL_TIMEOUT_S:
            raise RunError(f"sim time stopped at {monitor.sim_time_s:.3f} s for "
                           f"{STALL_TIMEOUT_S:g} s of wall time; see {bag_dir}/logs "
                           "(in lockstep the plant's diagnostics name the input it waits for)")
        # Done: in lockstep once the plant ended the run, else once every goal is reached.
        done = monitor.plant_end_s is not None if monitor.lockstep else reached == total
        if now - last_print >= 1.0 or done:  # the last look for a foreign graph too
            monitor.check_alone(final=done)
            rtf_now = sim_time / max(now - wall_start, 1e-9)
            progress(f"goal {min(reached + 1, total)}/{total}  reached {reached}  "
                     f"sim {sim_time:6.1f} s  rtf {rtf_now:4.2f}")
            last_print = now
        if monitor.lockstep:
            # The plant ends a lockstep run at the scenario's end (docs/lockstep.md#the-end).
            if monitor.plant_end_s is not None:
                if reached < total:
                    progress(f"timeout: {scenario.timeout:g} s of sim time passed (the plant "
                             f"ended the run at {monitor.plant_end_s:g} s)")
                return reached, timing()
        elif reached == total:
            return reached, timing()
        elif sim_time > scenario.timeout:
            progress(f"timeout: {scenario.timeout:g} s of sim time passed")
            return reached, timing()
        dead = group.dead()
        if dead:
            raise RunError(f"node(s) exited during the run: {dead}; see {bag_dir}/logs")


def _report_cpu(route: RouteTiming, progress: Progress) -> None:
    cores = {n: c / max(route.wall_s, 1e-9) for n, c in route.cpu_s.items()}
    progress(f"CPU while the route ran ({route.wall_s:.1f} s wall, rtf "
             f"{route.sim_s / max(route.wall_s, 1e-9):.2f}): {sum(cores.values()):.2f} cores; "
             + ", ".join(f"{n} {c:.0%}" for n, c in sorted(cores.items(), key=lambda kv: -kv[1])))


def _analyze(bag_dir: Path, progress: Progress) -> None:
    try:
        metrics = analyze_bag(bag_dir)
    except BagInputError as exc:  # e.g. interrupted before the plant published
        progress(f"no analysis: {exc}")
    else:
        progress(format_metrics(metrics))
        progress(f"bag, metrics.json and figures/ in {bag_dir}")


def run_scenario(
    scenario: Scenario,
    out_dir: Path,
    *,
    rtf: float = DEFAULT_RTF,
    lockstep: bool = False,
    compose: bool = False,
    sched_policy: str = DEFAULT_SCHED_POLICY,
    progress: Progress = print,
    analyze: bool = True,
    foxglove_port: int | None = None,
) -> RunResult:
    """Run one scenario end to end; see the module docstring.

    ``lockstep``: the plant waits for the chain at every tick (docs/lockstep.md), so the
    same scenario and seed give the same run bit for bit; ``rtf`` 0 is then as fast as
    the machine allows. ``compose``: every node but the recorder in one process (not the
    default; ``harness/composed.py``). ``sched_policy``: a key of
    ``scheduling.SCHED_POLICIES``, the Linux scheduling policy of every node process.
    ``foxglove_port``: also start the foxglove_bridge, serving on 127.0.0.1 at that port
    (the parameter file's ``host``; 0: any free port, logged in its log file).

    Raises:
        ValueError: ``sched_policy`` is not one of them.
        RunError: the graph did not come up, or a node died during the run.
    """
    if sched_policy not in SCHED_POLICIES:
        raise ValueError(f"sched_policy must be one of {', '.join(SCHED_POLICIES)}, "
                         f"got {sched_policy!r}")
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    bag_dir = out_dir / f"{scenario.name}_{scenario.controller}_{stamp}"
    out_dir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="omni_humanoid_run_"))
    log_dir = work / "logs"
    log_dir.mkdir()
    domain = fresh_domain_id()
    env = node_environment(domain)
    env[SCHED_POLICY_ENV] = sched_policy
    keep_own_discovery_local()
    overrides = node_overrides(scenario, bag_dir, rtf, lockstep=lockstep)
    group = ProcessGroup(env, log_dir)
    nodes = node_set(scenario.controller)
    graph_nodes = ["recorder", *nodes, *([BRIDGE] if foxglove_port is not None else [])]
    mode = (("lockstep, " if lockstep else "")
            + (f"foxglove port {foxglove_port}, " if foxglove_port is not None else "")
            + ("composed, " if compose else "")
            + f"rtf {rtf:g}, {SCHED_POLICIES[sched_policy]}")
    progress(f"run {scenario.name} ({scenario.controller}, {mode}) on ROS_DOMAIN_ID={domain}:"
             f" {len(scenario.goals)} goals, output {bag_dir}")
    wall0 = time.monotonic()
    monitor = RunMonitor(domain, graph_nodes, lockstep=lockstep)
    reached, route = 0, None
    stop = _StopRequest()
    previous_handlers = {sig: signal.signal(sig, stop.handle)
                         for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        group.start("recorder", params_files_for("recorder", overrides["recorder"], work),
                    niceness=0 if lockstep else RECORDER_NICENESS)
        if foxglove_port is not None:
            group.start(BRIDGE, params_files_for(BRIDGE, {"port": foxglove_port}, work),
                        niceness=BRIDGE_NICENESS)
        if compose:
            group.start("composed", params_files_for_nodes(nodes, overrides, work),
                        composed=nodes)
            nodes = ["composed"]
        else:
            for name in nodes:
                group.start(name, params_files_for(name, overrides.get(name, {}), work))
        monitor.wait_for_graph(group, GRAPH_TIMEOUT_S, stop.check)
        progress(f"graph up after {time.monotonic() - wall0:.1f} s; sending goals")
        reached, route = _drive_route(scenario, monitor, group, stop, progress, bag_dir)
        # Stop only once the bag holds every /goal_reached this process saw: a fixed 0.5 s
        # lost the last one in 2 of 60 loaded sweep runs (the recorder runs at niceness 10).
        if not monitor.wait_until_recorded(RECORDER_CATCH_UP_S):
            progress(f"warning: after {RECORDER_CATCH_UP_S:.0f} s the recorder had not "
                     "written every /goal_reached; the bag may lack the last")
        monitor.spin_for(0.2)  # and the messages just after it
        _report_cpu(route, progress)
    except KeyboardInterrupt:
        progress("interrupted: stopping every node")
    finally:
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
        monitor.close()
        outcome = group.stop(nodes + ([BRIDGE] if foxglove_port is not None else []))
        outcome.update(group.stop(["recorder"]))
        group.close_logs()
        progress("stopped: " + ", ".join(f"{n} ({o})" for n, o in outcome.items()))
        if bag_dir.is_dir():
            shutil.copytree(log_dir, bag_dir / "logs", dirs_exist_ok=True)
            write_params_record(bag_dir / RUN_PARAMS_FILE,
                                ["recorder", *node_set(scenario.controller)], overrides)
        shutil.rmtree(work, ignore_errors=True)
    wall = time.monotonic() - wall0
    sim_time = route.sim_s if route is not None else 0.0
    progress(f"{reached}/{len(scenario.goals)} goals reached in {sim_time:.1f} s sim "
             f"({wall:.1f} s wall)")
    if analyze:
        _analyze(bag_dir, progress)
    return RunResult(bag_dir, len(scenario.goals), reached, sim_time, wall, route)
