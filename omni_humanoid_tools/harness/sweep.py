"""``omni-humanoid sweep``: many seeded random routes, each run by both controllers.

A sweep plans ``routes x seeds x controllers`` runs (:func:`plan_sweep`): the routes of
``random_routes.py``, each driven with every noise seed and controller, with the
``--params`` overrides merged into every scenario. It writes the plan and one scenario file
per run, runs each as a task (``sweep_task.py``: its own ``omni-humanoid run --lockstep
--rtf 0`` process, which takes its own ROS_DOMAIN_ID, ``run.fresh_domain_id``) on an
executor (``sweep_executors.py``: ``jobs`` at a time here, or on a Dask cluster), and
summarises the records the tasks computed from their bags (:func:`write_summary`). The
output folder::

    sweep.yaml                        the plan: options, route bounds and every run
    scenarios/<run>.yaml              one scenario per run
    runs/<run>/run.log                the run's output
    runs/<run>/<run>_<UTC stamp>/     its run directory (bag, params.yaml, metrics.json, ...)
    runs/<run>/retried                if a Dask worker died running it (run again once)
    summary.json, summary.md, sweep.png

``<run>`` is ``<route>_s<seed>_<controller>``. In lockstep a run does not depend on the
machine's load, or on the machine, so a sweep repeats exactly; ``--summarize`` rebuilds
the summary from the bags without running anything (:func:`summarize`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from omni_humanoid_tools.analysis.report import json_ready
from omni_humanoid_tools.analysis.sweep_figure import sweep_figure
from omni_humanoid_tools.analysis.sweep_summary import (
    ControllerSummary,
    SweepRecord,
    controller_summaries,
    summary_json,
    summary_markdown,
)
from omni_humanoid_tools.errors import BagInputError
from omni_humanoid_tools.harness import random_routes, sweep_task
from omni_humanoid_tools.harness.param_files import check_node_params
from omni_humanoid_tools.harness.scenario import Scenario, load_scenario, read_yaml_file
from omni_humanoid_tools.harness.stack import run_params
from omni_humanoid_tools.harness.sweep_executors import Executor
from omni_humanoid_tools.harness.sweep_task import RUN_LOG, RunOutcome, RunTask

PLAN_FILE = "sweep.yaml"
SCENARIOS_DIR = "scenarios"
RUNS_DIR = "runs"
SUMMARY_JSON = "summary.json"
#: In a run's folder when a worker died running it and another ran it again.
RETRIED_FILE = "retried"
SUMMARY_MD = "summary.md"
FIGURE = "sweep.png"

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
    return sweep_task.run_dir_in(out_dir / RUNS_DIR / run.run_id)


def run_task(out_dir: Path, run: SweepRun, *, compose: bool = False, keep_bag: bool = True
             ) -> RunTask:
    """``run`` as a task: its scenario file's text (written by :func:`write_plan`)."""
    text = (out_dir / SCENARIOS_DIR / f"{run.run_id}.yaml").read_text(encoding="utf-8")
    return RunTask(run.run_id, run.route, text, compose=compose, keep_bag=keep_bag)


def _result(outcome: RunOutcome, log: Path) -> str:
    """One line on a finished run, from the metrics.json its own analysis wrote."""
    metrics, code = outcome.metrics, outcome.code
    if metrics is None:
        return f"exit {code}, no metrics (see {log})"
    text = f"{metrics['reached_count']}/{metrics['goal_count']} reached"
    if metrics.get("max_final_error_m") is not None:
        text += f", worst error {metrics['max_final_error_m'] * 1e3:.1f} mm"
    if metrics.get("total_time_s") is not None:
        text += f", {metrics['total_time_s']:.2f} s"
    return text if code == 0 else f"exit {code}: {text} (see {log})"


def run_plan(out_dir: Path, runs: Sequence[SweepRun], executor: Executor, *,
             progress: Progress = print, compose: bool = False, keep_bags: bool = True
             ) -> list[SweepRecord]:
    """Run every planned run on ``executor`` (each with ``--compose`` if ``compose``;
    without its run directory unless ``keep_bags``); returns the records, in plan order.

    An interrupt (Ctrl-C) stops the running runs, which stop their nodes; then it is
    raised again (``sweep_executors``).
    """
    tasks = [run_task(out_dir, run, compose=compose, keep_bag=keep_bags) for run in runs]
    index = {run.run_id: (i, run) for i, run in enumerate(runs, start=1)}
    records: dict[str, SweepRecord] = {}

    def done(outcome: RunOutcome) -> None:
        i, run = index[outcome.run_id]
        records[outcome.run_id] = outcome.record
        if outcome.attempt > 1:
            (out_dir / RUNS_DIR / run.run_id / RETRIED_FILE).write_text(
                f"run {outcome.attempt} times: a worker died running it\n", encoding="utf-8")
        retried = (", run again after its first worker died" if outcome.attempt > 1
                   else "")
        progress(f"run {i}/{len(runs)}  {run.route} seed {run.scenario.seed} "
                 f"{run.scenario.controller}: "
                 f"{_result(outcome, out_dir / RUNS_DIR / run.run_id / RUN_LOG)} "
                 f"({outcome.wall_s:.0f} s wall on {outcome.worker}{retried})")

    executor.run(out_dir, tasks, done)
    return [records[run.run_id] for run in runs if run.run_id in records]


def run_record(out_dir: Path, run: SweepRun) -> SweepRecord:
    """The summary's record of one run, from its bag (what failed when there is none)."""
    return sweep_task.record_from_bag(
        run.run_id, run.route, yaml.safe_dump(scenario_data(run.scenario)),
        out_dir / RUNS_DIR / run.run_id)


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
    """Analyse every run of the sweep in ``out_dir`` from its bag; write summary.json,
    summary.md and sweep.png there (:func:`write_summary`); returns the per-controller
    summaries.

    Raises:
        BagInputError: ``out_dir`` holds no sweep plan.
        ScenarioError: a scenario file of the plan is missing or bad.
    """
    _plan, runs = read_plan(out_dir)
    records = []
    for i, run in enumerate(runs, start=1):
        record = run_record(out_dir, run)
        records.append(record)
        progress(f"analysed {i}/{len(runs)}  {run.run_id}: {record.failure or 'ok'}")
    return write_summary(out_dir, records)


def write_summary(out_dir: Path, records: Sequence[SweepRecord]) -> list[ControllerSummary]:
    """The summary of the sweep in ``out_dir`` from its runs' records: summary.json,
    summary.md and sweep.png; returns the per-controller summaries. A planned run without
    a record (interrupted before it ran) counts as not run."""
    plan, runs = read_plan(out_dir)
    by_id = {r.run_id: r for r in records}
    records = [by_id.get(run.run_id) or run_record(out_dir, run) for run in runs]
    summaries = controller_summaries(records)
    options = {k: v for k, v in plan.items() if k != "runs"}
    retried = [run.run_id for run in runs
               if (out_dir / RUNS_DIR / run.run_id / RETRIED_FILE).is_file()]
    (out_dir / SUMMARY_JSON).write_text(json.dumps(json_ready(
        {**summary_json(summaries, records, options), "retried": retried}), indent=2) + "\n")
    text = summary_markdown(summaries, _intro(plan, runs, out_dir))
    if retried:
        text += ("\n## Runs run again\n\nA worker died running each of these, and another "
                 "ran it again:\n\n" + "".join(f"- `{r}`\n" for r in retried))
    (out_dir / SUMMARY_MD).write_text(text)
    tolerances = {r.scenario.tolerance for r in runs}
    sweep_figure(records, out_dir / FIGURE,
                 tolerance_m=tolerances.pop() if len(tolerances) == 1 else None,
                 box_m=float(plan.get("box_m", random_routes.BOX_M)))
    return summaries


def run_sweep(out_dir: Path, options: SweepOptions, executor: Executor, *,
              progress: Progress = print, compose: bool = False, keep_bags: bool = True
              ) -> list[ControllerSummary]:
    """Plan the sweep, write the plan into ``out_dir``, run it on ``executor`` and
    summarise it from the records the runs returned.

    ``compose``: each run with ``--compose`` (faster; in lockstep the same bags).
    ``keep_bags``: False keeps only each run's run.log and metrics.json.

    Raises:
        KeyboardInterrupt: after the running runs have stopped (:func:`run_plan`).
    """
    runs = plan_sweep(options)
    write_plan(out_dir, options, runs)
    progress(f"sweep: {len(runs)} runs on {executor.describe()}, into {out_dir}")
    records = run_plan(out_dir, runs, executor, progress=progress, compose=compose,
                       keep_bags=keep_bags)
    return write_summary(out_dir, records)
