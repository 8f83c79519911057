"""``omni-humanoid bench stack|recorder``: what the stack costs and whether it keeps its rates.

* :func:`bench_stack` runs a scenario with the harness and reports, for the route (goals
  sent to last goal reached): the cores each process used and their total (from
  ``/proc``), the achieved real-time factor, each loop's achieved rate, duplicate and
  missed ticks and longest gap (from the recorded output stamps), and the recorder's
  CPU per recorded message.
* :func:`bench_recorder` publishes ``topics`` topics at ``rate_hz`` from one process into
  a recorder in another, and reports the recorder's CPU per message and the messages it
  lost (published minus recorded, per topic).

Benchmarks, not tests: the numbers depend on the machine and its load. Quote medians of
several runs. :func:`wake_probe` measures one part of the machine's state that moves them
most here, the CPU a thread's work takes right after a sleep; ``bench stack`` reports it
with every run.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omni_humanoid_ros.topics import ALL_TOPICS
from omni_humanoid_tools.analysis.metrics import compute_metrics
from omni_humanoid_tools.analysis.run_data import load_run
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.errors import RunError
from omni_humanoid_tools.harness.processes import ProcessGroup
from omni_humanoid_tools.harness.run import fresh_domain_id, node_environment, run_scenario
from omni_humanoid_tools.harness.scenario import DEFAULT_SCHED_POLICY, Scenario
from omni_humanoid_tools.harness.stack import params_files_for


def _messages_between(bag_dir: Path, start_s: float, end_s: float) -> int:
    """Messages of a bag logged within [start_s, end_s] of its log clock."""
    count = 0
    with BagReader(bag_dir) as bag:
        for _topic, log_ns, _data in bag.raw_messages():
            if start_s <= log_ns * 1e-9 <= end_s:
                count += 1
    return count


#: The work :func:`wake_probe` times: 200 integer additions (about 4 us of CPU in a loop).
PROBE_ADDITIONS = 200
#: The sleep before each timed sample of :func:`wake_probe`: one 250 Hz period (s).
PROBE_SLEEP_S = 0.004


def _probe_work() -> int:
    total = 0
    for i in range(PROBE_ADDITIONS):
        total += i
    return total


def wake_probe(samples: int = 200, *, sleep: Callable[[float], None] = time.sleep,
               clock_ns: Callable[[], int] = time.thread_time_ns) -> dict[str, float]:
    """The median thread CPU (us) of a fixed piece of Python work, in a tight loop and
    right after a ``PROBE_SLEEP_S`` sleep, over ``samples`` samples each.

    On this machine the second has been 18 us on one day and 4 us on another while the
    first stayed at about 4 us; the stack's cores followed it (docs/performance.md).
    """
    def median_us(pause_s: float) -> float:
        costs = []
        for _ in range(samples):
            if pause_s:
                sleep(pause_s)
            start = clock_ns()
            _probe_work()
            costs.append(clock_ns() - start)
        return statistics.median(costs) / 1e3

    return {"work_us_hot": median_us(0.0), "work_us_after_sleep": median_us(PROBE_SLEEP_S)}


def bench_stack(scenario: Scenario, out_dir: Path, *, rtf: float, lockstep: bool,
                compose: bool = False, sched_policy: str = DEFAULT_SCHED_POLICY
                ) -> dict[str, Any]:
    """Run ``scenario`` and measure it (module docstring)."""
    machine = wake_probe()
    result = run_scenario(scenario, out_dir, rtf=rtf, lockstep=lockstep, compose=compose,
                          sched_policy=sched_policy,
                          progress=lambda text: print(text, file=sys.stderr))
    route = result.route
    if route is None:
        raise RunError("the route did not run; nothing to measure")
    metrics = compute_metrics(load_run(result.output_dir))
    loops = {}
    for node, loop in metrics["loops"].items():
        configured, achieved = loop["configured_rate_hz"], loop["achieved_rate_hz"]
        samples = max(loop["samples"], 1)
        loops[node] = {
            "configured_rate_hz": configured,
            "achieved_rate_hz": achieved,
            "rate_fraction": (achieved / configured if configured and achieved else None),
            "duplicate_ticks": loop["duplicate_ticks"],
            "missed_ticks": loop["missed_ticks"],
            "missed_fraction": loop["missed_ticks"] / (samples + loop["missed_ticks"]),
            "longest_gap_ms": loop["longest_gap_ms"],
        }
    cores = {n: c / route.wall_s for n, c in sorted(route.cpu_s.items())}
    recorded = _messages_between(result.output_dir, route.sim_start_s,
                                 route.sim_start_s + route.sim_s)
    return {
        "scenario": scenario.name,
        "controller": scenario.controller,
        "rtf_target": rtf,
        "lockstep": lockstep,
        "composed": compose,
        "sched_policy": sched_policy,
        "goals_reached": f"{result.goals_reached}/{result.goals_total}",
        "route_wall_s": route.wall_s,
        "route_sim_s": route.sim_s,
        "achieved_rtf": route.sim_s / route.wall_s,
        "cores_total": sum(cores.values()),
        "cores": cores,
        "loops": loops,
        "recorder_messages": recorded,
        "recorder_us_per_message": (route.cpu_s.get("recorder", 0.0) / recorded * 1e6
                                    if recorded else None),
        "bag": str(result.output_dir),
        "machine": machine,
    }


def bench_recorder(*, rate_hz: float, topics: int, duration_s: float) -> dict[str, Any]:
    """Publish ``topics`` topics at ``rate_hz`` for ``duration_s`` into a recorder."""
    if not 1 <= topics <= len(ALL_TOPICS):
        raise ValueError(f"topics must be in [1, {len(ALL_TOPICS)}], got {topics}")
    for name, value in (("rate_hz", rate_hz), ("duration_s", duration_s)):
        if not 0.0 < value < math.inf:
            raise ValueError(f"{name} must be positive and finite, got {value}")
    names = [t.name for t in ALL_TOPICS[:topics]]
    work = Path(tempfile.mkdtemp(prefix="omni_humanoid_bench_"))
    bag_dir = work / "bag"
    env = node_environment(fresh_domain_id())
    group = ProcessGroup(env, work)
    overrides = {"output": str(bag_dir), "topics": names}
    try:
        group.start("recorder", params_files_for("recorder", overrides, work))
        time.sleep(3.0)  # the recorder subscribes; discovery settles
        cpu0 = group.cpu_seconds()["recorder"]
        wall0 = time.monotonic()
        publisher = subprocess.run(
            [sys.executable, "-m", "omni_humanoid_tools.harness.bench_publisher",
             "--rate", str(rate_hz), "--duration", str(duration_s), *names],
            env=env, capture_output=True, text=True, check=True, timeout=duration_s + 60)
        time.sleep(0.5)  # the last poll
        wall = time.monotonic() - wall0
        cpu = group.cpu_seconds()["recorder"] - cpu0
    finally:
        group.stop(["recorder"])
        group.close_logs()
    sent: dict[str, int] = json.loads(publisher.stdout)
    with BagReader(bag_dir) as bag:
        recorded = bag.message_counts()
    total = sum(recorded.get(n, 0) for n in names)
    return {
        "rate_hz": rate_hz,
        "topics": topics,
        "duration_s": duration_s,
        "messages_published": sum(sent.values()),
        "messages_recorded": total,
        "lost": {n: sent[n] - recorded.get(n, 0) for n in names if sent[n] != recorded.get(n, 0)},
        "recorder_cores": cpu / wall,
        "recorder_us_per_message": cpu / total * 1e6 if total else None,
    }


#: ``bench sweep``'s fixed plan: 3 random routes x 1 seed x both controllers, composed.
BENCH_SWEEP_ROUTES, BENCH_SWEEP_SEEDS = 3, 1
BENCH_SWEEP_CONTROLLERS = ("cascade", "pid")
#: Core counts the 1000-run projection is given for: one machine, one 16-core node, 8 such.
PROJECTED_CORES = (1, 16, 128)
PROJECTED_RUNS = 1000


def bench_sweep(out_dir: Path, *, jobs: int, executor: str = "local") -> dict[str, Any]:
    """Run the fixed plan (:data:`BENCH_SWEEP_ROUTES` routes, ...) as a sweep into
    ``out_dir`` (new) and measure its throughput: runs per core-hour (from each run's own
    CPU, its nodes' and its summary record's) and per wall-hour (six runs over the sweep's
    wall time and its summary's), each run's graph
    start-up, route and record costs, and the wall time 1000 such runs would take on
    :data:`PROJECTED_CORES` cores at one run per core (CPU-bound, no other overhead)."""
    from omni_humanoid_tools.harness.sweep import (
        SweepOptions,
        plan_sweep,
        run_task,
        write_plan,
        write_summary,
    )
    from omni_humanoid_tools.harness.sweep_executors import DaskExecutor, LocalExecutor
    from omni_humanoid_tools.harness.sweep_task import RunOutcome

    options = SweepOptions(BENCH_SWEEP_ROUTES, BENCH_SWEEP_SEEDS, BENCH_SWEEP_CONTROLLERS)
    runs = plan_sweep(options)
    write_plan(out_dir, options, runs)
    tasks = [run_task(out_dir, run, compose=True) for run in runs]
    outcomes: list[RunOutcome] = []
    pool = LocalExecutor(jobs) if executor == "local" else DaskExecutor(None, jobs)
    start = time.monotonic()
    try:
        pool.run(out_dir, tasks, outcomes.append)
    finally:
        pool.close()
    runs_wall_s = time.monotonic() - start
    summary_start = time.monotonic()
    write_summary(out_dir, [o.record for o in outcomes])
    summary_s = time.monotonic() - summary_start
    failed = [o.run_id for o in outcomes if o.code != 0 or o.record.failure]
    cpu = [o.cpu_s + o.record_cpu_s for o in outcomes]
    per_run_cpu_s = statistics.mean(cpu)
    return {
        "plan": {"routes": BENCH_SWEEP_ROUTES, "seeds": BENCH_SWEEP_SEEDS,
                 "controllers": list(BENCH_SWEEP_CONTROLLERS), "composed": True,
                 "runs": len(tasks)},
        "executor": executor,
        "jobs": jobs,
        "cpu_count": os.cpu_count(),
        "runs_failed": failed,
        "wall_s": runs_wall_s,
        "summary_s": summary_s,
        "runs_per_core_hour": 3600.0 / per_run_cpu_s,
        "runs_per_wall_hour": len(outcomes) * 3600.0 / (runs_wall_s + summary_s),
        "per_run": [{"run": o.run_id, "wall_s": o.wall_s, "cpu_s": o.cpu_s,
                     "startup_s": o.startup_s, "record_cpu_s": o.record_cpu_s,
                     "sim_s": (o.metrics or {}).get("duration_s")} for o in outcomes],
        "projected_wall_s": {str(cores): PROJECTED_RUNS * per_run_cpu_s / cores
                             for cores in PROJECTED_CORES},
        "projected_runs": PROJECTED_RUNS,
        "machine": wake_probe(),
    }
