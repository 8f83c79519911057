"""``omni-humanoid sweep``: many seeded random routes, each run by both controllers.

A sweep plans ``routes x seeds x controllers`` runs (:func:`plan_sweep`): the routes of
``random_routes.py``, each driven with every noise seed and controller, with the
``--params`` overrides merged into every scenario. It writes the plan and one scenario file
per run, runs each as its own ``omni-humanoid run --lockstep --rtf 0`` process, ``jobs`` at
a time (each process takes its own ROS_DOMAIN_ID: ``run.fresh_domain_id``), and then
summarises the bags (:func:`summarize`). The output folder::

    sweep.yaml                        the plan: options, route bounds and every run
    scenarios/<run>.yaml              one scenario per run
    runs/<run>/run.log                the run's output
    runs/<run>/<run>_<UTC stamp>/     its run directory (bag, params.yaml, metrics.json, ...)
    summary.json, summary.md, sweep.png

``<run>`` is ``<route>_s<seed>_<controller>``. In lockstep a run does not depend on the
machine's load, so a sweep repeats exactly; ``--summarize`` rebuilds the summary from the
bags without running anything.
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import yaml

from omni_humanoid_tools.analysis.failure import classify_failure, run_envelope
from omni_humanoid_tools.analysis.metrics import compute_metrics
from omni_humanoid_tools.analysis.report import METRICS_FILE, json_ready
from omni_humanoid_tools.analysis.run_data import load_run
from omni_humanoid_tools.analysis.sweep_figure import sweep_figure
from omni_humanoid_tools.analysis.sweep_summary import (
    ControllerSummary,
    SweepRecord,
    controller_summaries,
    summary_json,
    summary_markdown,
)
from omni_humanoid_tools.errors import BagInputError
from omni_humanoid_tools.harness import random_routes
from omni_humanoid_tools.harness.param_files import check_node_params
from omni_humanoid_tools.harness.scenario import Scenario, load_scenario, read_yaml_file
from omni_humanoid_tools.harness.stack import run_params

PLAN_FILE = "sweep.yaml"
SCENARIOS_DIR = "scenarios"
RUNS_DIR = "runs"
RUN_LOG = "run.log"
SUMMARY_JSON = "summary.json"
SUMMARY_MD = "summary.md"
FIGURE = "sweep.png"
#: Wall time a run is given to stop after the sweep forwards an interrupt to it (s).
STOP_TIMEOUT_S = 60.0
#: Interval between checks of the running processes (s).
POLL_S = 0.5

Progress = Callable[[str], None]


@dataclass(frozen=True)
class SweepOptions:
    """What a sweep runs: the route count and seed, noise seeds, controllers and overrides.

    Attributes:
        routes: random routes (``random_routes(routes, route_seed)``).
        seeds: noise seeds ``0 .. seeds-1``, each route run with each.
        controllers: each route and seed run with each.
        route_seed: the seed of the routes.
        params: ``{node or "/**": {param: value}}``, merged into every scenario's params.
        start_yaw_deg: every route's initial yaw in ``odom`` (deg; the goals stay where
            they are in ``odom``): the odometry was calibrated at 0, and the plant's floor
            contact depends on the heading in the world (README.md "Known limitations").
    """

    routes: int
    seeds: int
    controllers: tuple[str, ...]
    route_seed: int = 0
    params: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    start_yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_yaw_deg) and abs(self.start_yaw_deg) <= 180.0):
            raise ValueError(f"the start yaw must be within [-180, 180] deg, got "
                             f"{self.start_yaw_deg}")


@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep: a route with a noise seed and a controller, as a scenario."""

    route: str
    scenario: Scenario

    @property
    def run_id(self) -> str:
        """``<route>_s<seed>_<controller>``: its scenario file's stem and its folder."""
        return f"{self.scenario.name}_{self.scenario.controller}"


def load_sweep_params(path: Path) -> dict[str, dict[str, Any]]:
    """Read and check a ``--params`` file: ``{node or "/**": {param: value}}``.

    Raises:
        ScenarioError: unreadable or not YAML, not that shape, an unknown node, or a
            parameter the node (for ``/**``: any node) does not declare; one line.
    """
    data = read_yaml_file(path, "--params")
    if data is None:
        return {}
    return check_node_params(data, f"--params {path}")


def plan_sweep(options: SweepOptions) -> list[SweepRun]:
    """Every run of the sweep, route by route, then seed, then controller.

    Raises:
        ValueError: fewer than one route, seed or controller.
    """
    if options.routes < 1 or options.seeds < 1 or not options.controllers:
        raise ValueError("a sweep needs at least one route, seed and controller")
    start = (0.0, 0.0, math.radians(options.start_yaw_deg))
    runs = []
    for route in random_routes.random_routes(options.routes, options.route_seed):
        for seed in range(options.seeds):
            for controller in options.controllers:
                scenario = dataclasses.replace(
                    route, name=f"{route.name}_s{seed}", seed=seed, controller=controller,
                    params=run_params(options.params, controller), initial_pose=start)
                runs.append(SweepRun(route.name, scenario))
    return runs


def scenario_data(scenario: Scenario) -> dict[str, Any]:
    """A scenario as the mapping of its file (``parse_scenario`` reads it back)."""
    x, y, yaw = scenario.initial_pose
    return {"name": scenario.name, "initial_pose": {"x": x, "y": y, "yaw": yaw},
            "goals": [list(g) for g in scenario.goals], "tolerance": scenario.tolerance,
            "timeout": scenario.timeout, "controller": scenario.controller,
            "seed": scenario.seed, "sensor_noise": scenario.sensor_noise,
            "params": scenario.params}


def write_plan(out_dir: Path, options: SweepOptions, runs: Sequence[SweepRun]) -> Path:
    """Write sweep.yaml and every run's scenario file into ``out_dir``; returns sweep.yaml."""
    (out_dir / SCENARIOS_DIR).mkdir(parents=True, exist_ok=True)
    for run in runs:
        (out_dir / SCENARIOS_DIR / f"{run.run_id}.yaml").write_text(
            yaml.safe_dump(scenario_data(run.scenario), sort_keys=False,
                           default_flow_style=None), encoding="utf-8")
    plan = {**dataclasses.asdict(options), "controllers": list(options.controllers),
            "box_m": random_routes.BOX_M, "segment_m": [random_routes.MIN_SEGMENT_M,
                                                        random_routes.MAX_SEGMENT_M],
            "runs": [{"id": r.run_id, "route": r.route} for r in runs]}
    path = out_dir / PLAN_FILE
    path.write_text(yaml.safe_dump(plan, sort_keys=False, default_flow_style=None),
                    encoding="utf-8")
    return path


def read_plan(out_dir: Path) -> tuple[dict[str, Any], list[SweepRun]]:
    """The plan of the sweep in ``out_dir`` and its runs, their scenarios read back.

    Raises:
        BagInputError: no readable sweep.yaml there.
        ScenarioError: a scenario file of the plan is missing or bad.
    """
    try:
        plan = yaml.safe_load((out_dir / PLAN_FILE).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise BagInputError(f"{out_dir} holds no readable {PLAN_FILE}: "
                            f"{' '.join(str(exc).split())}") from exc
    if not isinstance(plan, dict) or not isinstance(plan.get("runs"), list):
        raise BagInputError(f"{out_dir / PLAN_FILE} has no list of runs")
    runs = [SweepRun(str(r["route"]),
                     load_scenario(out_dir / SCENARIOS_DIR / f"{r['id']}.yaml"))
            for r in plan["runs"]]
    return plan, runs


def run_dir_of(out_dir: Path, run: SweepRun) -> Path | None:
    """The newest run directory of ``run`` (one with a metadata.yaml), or None."""
    found = sorted(p.parent for p in (out_dir / RUNS_DIR / run.run_id).glob("*/metadata.yaml"))
    return found[-1] if found else None


def _result(out_dir: Path, run: SweepRun, code: int) -> str:
    """One line on a finished run, from the metrics.json its own analysis wrote."""
    run_dir = run_dir_of(out_dir, run)
    try:
        metrics = json.loads((run_dir / METRICS_FILE).read_text()) if run_dir else None
    except (OSError, ValueError):
        metrics = None
    log = out_dir / RUNS_DIR / run.run_id / RUN_LOG
    if metrics is None:
        return f"exit {code}, no metrics (see {log})"
    text = f"{metrics['reached_count']}/{metrics['goal_count']} reached"
    if metrics.get("max_final_error_m") is not None:
        text += f", worst error {metrics['max_final_error_m'] * 1e3:.1f} mm"
    if metrics.get("total_time_s") is not None:
        text += f", {metrics['total_time_s']:.2f} s"
    return text if code == 0 else f"exit {code}: {text} (see {log})"


def run_plan(out_dir: Path, runs: Sequence[SweepRun], *, jobs: int,
             progress: Progress = print, compose: bool = False) -> dict[str, int]:
    """Run every planned run, ``jobs`` at a time (each with ``--compose`` if
    ``compose``); returns each run's exit code.

    An interrupt (Ctrl-C) is passed on to the running runs, which stop their nodes; then it
    is raised again.
    """
    pending = list(enumerate(runs, start=1))
    running: dict[str, tuple[int, SweepRun, subprocess.Popen[bytes], IO[bytes], float]] = {}
    codes: dict[str, int] = {}
    try:
        while pending or running:
            while pending and len(running) < jobs:
                index, run = pending.pop(0)
                folder = out_dir / RUNS_DIR / run.run_id
                folder.mkdir(parents=True, exist_ok=True)
                log_file = (folder / RUN_LOG).open("wb")
                command = [sys.executable, "-m", "omni_humanoid_tools.harness.cli", "run",
                           str(out_dir / SCENARIOS_DIR / f"{run.run_id}.yaml"),
                           "--lockstep", "--rtf", "0", "--out", str(folder),
                           *(["--compose"] if compose else [])]
                # Its own session: a Ctrl-C reaches the sweep, which passes it on once.
                process = subprocess.Popen(command, stdout=log_file, stderr=subprocess.STDOUT,
                                           start_new_session=True)
                running[run.run_id] = (index, run, process, log_file, time.monotonic())
            time.sleep(POLL_S)
            for run_id, (index, run, process, log, start) in list(running.items()):
                code = process.poll()
                if code is None:
                    continue
                log.close()
                del running[run_id]
                codes[run_id] = code
                progress(f"run {index}/{len(runs)}  {run.route} seed {run.scenario.seed} "
                         f"{run.scenario.controller}: {_result(out_dir, run, code)} "
                         f"({time.monotonic() - start:.0f} s wall)")
    except KeyboardInterrupt:
        progress(f"interrupted: stopping {len(running)} run(s)")
        for _index, _run, process, _log, _start in running.values():
            process.send_signal(signal.SIGINT)
        for _index, _run, process, log, _start in running.values():
            try:
                process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            log.close()
        raise
    return codes


def run_record(out_dir: Path, run: SweepRun) -> SweepRecord:
    """The summary's record of one run, from its bag (what failed when there is none)."""
    scenario = run.scenario
    base = SweepRecord(run.run_id, run.route, scenario.seed, scenario.controller,
                       scenario.goals, 0, None, None, None, None, None)
    folder = out_dir / RUNS_DIR / run.run_id
    run_dir = run_dir_of(out_dir, run)
    if run_dir is None:
        failure = (f"no bag recorded (see {folder / RUN_LOG})" if folder.is_dir()
                   else "not run")
        return dataclasses.replace(base, failure=failure)
    try:
        data = load_run(run_dir)
    except BagInputError as exc:
        return dataclasses.replace(base, failure=f"no analysis: {exc}")
    metrics = compute_metrics(data)
    return dataclasses.replace(
        base, reached=int(metrics["reached_count"]),
        max_final_error_m=metrics["max_final_error_m"],
        max_deviation_m=metrics["max_deviation_m"], total_time_s=metrics["total_time_s"],
        time_ratio=metrics["time_ratio"],
        failure=classify_failure(metrics, run_envelope(data, run_dir)))


def _intro(plan: Mapping[str, Any], runs: Sequence[SweepRun], out_dir: Path) -> str:
    controllers = list(dict.fromkeys(r.scenario.controller for r in runs))
    seeds = sorted({r.scenario.seed for r in runs})
    routes = list(dict.fromkeys(r.route for r in runs))
    tolerances = sorted({r.scenario.tolerance for r in runs})
    low, high = plan.get("segment_m", (random_routes.MIN_SEGMENT_M,
                                       random_routes.MAX_SEGMENT_M))
    params = plan.get("params") or {}
    return "\n".join([
        f"# Sweep: {len(routes)} random routes x {len(seeds)} noise seeds x "
        f"{', '.join(controllers)} ({len(runs)} runs)",
        "",
        f"Routes: `random_routes({len(routes)}, seed={plan.get('route_seed', 0)})`, 3-4 "
        f"goals each from the origin at yaw {plan.get('start_yaw_deg', 0.0):g} deg, inside "
        f"±{plan.get('box_m', random_routes.BOX_M)} m, "
        "segments "
        f"{low}-{high} m, tolerance "
        f"{', '.join(f'{t * 1e3:g}' for t in tolerances)} mm; default sensor noise, seeds "
        f"{seeds[0]}-{seeds[-1]}; each run `omni-humanoid run --lockstep --rtf 0`. "
        f"Overrides (`--params`): {json.dumps(params) if params else 'none'}.",
        "",
        "Per controller, median / 95th percentile / worst over the runs that reached every "
        "goal: the run's worst true final error (ground truth at each `/goal_reached`), its "
        "max cross-track deviation, its route time (first goal sent to last reached) and "
        "that time over the per-axis time-optimal bound. Rebuilt by `omni-humanoid sweep "
        f"--summarize {out_dir}`.",
    ])


def summarize(out_dir: Path, *, progress: Progress = print) -> list[ControllerSummary]:
    """Analyse every run of the sweep in ``out_dir``; write summary.json, summary.md and
    sweep.png there; returns the per-controller summaries.

    Raises:
        BagInputError: ``out_dir`` holds no sweep plan.
        ScenarioError: a scenario file of the plan is missing or bad.
    """
    plan, runs = read_plan(out_dir)
    records = []
    for i, run in enumerate(runs, start=1):
        record = run_record(out_dir, run)
        records.append(record)
        progress(f"analysed {i}/{len(runs)}  {run.run_id}: {record.failure or 'ok'}")
    summaries = controller_summaries(records)
    options = {k: v for k, v in plan.items() if k != "runs"}
    (out_dir / SUMMARY_JSON).write_text(json.dumps(
        json_ready(summary_json(summaries, records, options)), indent=2) + "\n")
    (out_dir / SUMMARY_MD).write_text(summary_markdown(summaries, _intro(plan, runs, out_dir)))
    tolerances = {r.scenario.tolerance for r in runs}
    sweep_figure(records, out_dir / FIGURE,
                 tolerance_m=tolerances.pop() if len(tolerances) == 1 else None,
                 box_m=float(plan.get("box_m", random_routes.BOX_M)))
    return summaries


def run_sweep(out_dir: Path, options: SweepOptions, *, jobs: int,
              progress: Progress = print, compose: bool = False) -> list[ControllerSummary]:
    """Plan the sweep, write the plan into ``out_dir``, run it and summarise it.

    ``compose``: each run with ``--compose`` (faster; in lockstep the same bags).

    Raises:
        KeyboardInterrupt: after the running runs have stopped (:func:`run_plan`).
    """
    runs = plan_sweep(options)
    write_plan(out_dir, options, runs)
    progress(f"sweep: {len(runs)} runs, {jobs} at a time, into {out_dir}")
    run_plan(out_dir, runs, jobs=jobs, progress=progress, compose=compose)
    return summarize(out_dir, progress=progress)
