"""``omni-humanoid``: the harness command line.

Each subcommand is one ``_cmd_<name>(args) -> int`` function plus one entry in
:data:`SUBCOMMANDS` that adds its arguments; :func:`main` builds the parser from that table.
Exit codes: 0 success, 1 the command ran but its goal failed (e.g. goals not reached),
2 bad input (missing directory, not a bag), reported as one line on stderr.

Each command imports what it runs inside its ``_cmd_`` function, not at the top: that
hides no import cycle (there is none), it keeps ``analyze``, ``compare`` and ``recover``
free of rclpy and pybullet (test_analysis.py checks it) and the start-up short.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from omni_humanoid_ros.scheduling import SCHED_POLICIES
from omni_humanoid_tools.config import FoxgloveBridgeConfig
from omni_humanoid_tools.errors import BagInputError, RunError, ScenarioError
from omni_humanoid_tools.harness import golden
from omni_humanoid_tools.harness.scenario import DEFAULT_RTF, DEFAULT_SCHED_POLICY
from omni_humanoid_tools.report import command as report_command

if TYPE_CHECKING:
    from omni_humanoid_tools.harness.sweep_executors import Executor

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
#: ``run --foxglove``'s port when none is given: the bridge's default.
FOXGLOVE_PORT = FoxgloveBridgeConfig().port


def _cmd_analyze(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.analysis.report import analyze, format_metrics

    metrics = analyze(args.bag_dir)
    print(format_metrics(metrics))
    print(f"wrote {Path(args.bag_dir) / 'metrics.json'} and {Path(args.bag_dir) / 'figures'}/")
    return EXIT_OK


def _cmd_compare(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.analysis.comparison import compare

    table = compare(args.bag_dirs, out=args.out)
    print(table.markdown() if args.markdown else table.render())
    if args.out is not None:
        print(f"wrote {args.out}")
    return EXIT_OK


def _cmd_recover(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.bag.recovery import recover

    print(recover(args.bag_dir).summary())
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.harness.run import run_scenario
    from omni_humanoid_tools.harness.scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario)
        if args.controller is not None:
            scenario = dataclasses.replace(scenario, controller=args.controller)
        if args.sensor_noise is not None:
            scenario = dataclasses.replace(scenario, sensor_noise=args.sensor_noise)
    except ScenarioError as exc:
        print(f"omni-humanoid run: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        print(f"omni-humanoid run: error: --foxglove port must be in [0, 65535], "
              f"got {args.foxglove}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not (args.rtf == 0.0 or 0.01 <= args.rtf <= 100.0):
        print(f"omni-humanoid run: error: --rtf must be 0 or in [0.01, 100], got {args.rtf}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file of that name, no permission, ...
        print(f"omni-humanoid run: error: --out {args.out}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        result = run_scenario(scenario, args.out, rtf=args.rtf, lockstep=args.lockstep,
                              compose=args.compose, sched_policy=args.sched_policy,
                              foxglove_port=args.foxglove, analyze=not args.no_analysis)
    except RunError as exc:
        print(f"omni-humanoid run: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK if result.ok else EXIT_FAILED


def _add_run(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML (config/scenarios/*.yaml)")
    parser.add_argument("--out", type=Path, default=Path("bags"),
                        help="folder for the run directory (default: bags)")
    parser.add_argument("--controller", choices=("cascade", "pid"), default=None,
                        help="override the scenario's controller")
    parser.add_argument("--sensor-noise", choices=("default", "none"), default=None,
                        help="override the scenario's sensor noise")
    parser.add_argument("--rtf", type=float, default=DEFAULT_RTF,
                        help="plant real-time factor; 0 = as fast as possible (default "
                             f"{DEFAULT_RTF:g})")
    parser.add_argument("--lockstep", action="store_true",
                        help="the plant waits for the chain at every tick: the same scenario "
                             "and seed give the same run bit for bit (docs/lockstep.md)")
    parser.add_argument("--compose", action="store_true",
                        help="run every node but the recorder in one process (cheaper; not "
                             "the default)")
    parser.add_argument("--foxglove", type=int, nargs="?", const=FOXGLOVE_PORT, default=None,
                        metavar="PORT",
                        help="also start the foxglove_bridge: the live view on "
                             f"ws://127.0.0.1:PORT (default {FOXGLOVE_PORT}; README \"View it "
                             "live\")")
    parser.add_argument("--no-analysis", action="store_true",
                        help="write no metrics.json and figures/ (`omni-humanoid analyze` "
                        "makes them later; a sweep's task makes them itself)")
    _add_sched_policy(parser)


def _add_sched_policy(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sched-policy", choices=tuple(SCHED_POLICIES),
                        default=DEFAULT_SCHED_POLICY,
                        help="Linux scheduling policy of every node process: batch "
                             "(SCHED_BATCH: a woken node does not preempt a running one) or "
                             f"other (SCHED_OTHER, Linux's default) (default "
                             f"{DEFAULT_SCHED_POLICY})")


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.target == "plant":
        from omni_humanoid_sim.bench import bench_plant
        from omni_humanoid_sim.config import DEFAULT_TIME_STEP_S

        step = DEFAULT_TIME_STEP_S if args.time_step is None else args.time_step
        try:
            result = bench_plant(args.duration, step)
        except ValueError as exc:  # its checks of --duration and --time-step
            print(f"omni-humanoid bench: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    elif args.target == "recorder":
        from omni_humanoid_tools.harness.bench import bench_recorder

        try:
            result = bench_recorder(rate_hz=args.rate_hz, topics=args.topics,
                                    duration_s=args.duration)
        except ValueError as exc:  # its checks of --rate-hz, --topics and --duration
            print(f"omni-humanoid bench: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    elif args.target == "odometry":
        from omni_humanoid_sim.odometry_check import check_odometry

        if args.jobs < 1 or args.routes < 1:
            print("omni-humanoid bench: error: --jobs and --routes must be >= 1",
                  file=sys.stderr)
            return EXIT_BAD_INPUT
        result = check_odometry(routes=args.routes, seed=args.seed, jobs=args.jobs)
    elif args.target == "sweep":
        from omni_humanoid_tools.harness.bench import bench_sweep

        if args.jobs < 1 or (args.work / "sweep.yaml").exists():
            print("omni-humanoid bench: error: --jobs must be >= 1 and --work must hold no "
                  "sweep yet", file=sys.stderr)
            return EXIT_BAD_INPUT
        try:
            result = bench_sweep(args.work, jobs=args.jobs, executor=args.executor)
        except ScenarioError as exc:
            print(f"omni-humanoid bench: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    else:
        from omni_humanoid_tools.harness.bench import bench_stack
        from omni_humanoid_tools.harness.scenario import load_scenario

        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as exc:
            print(f"omni-humanoid bench: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        try:
            result = bench_stack(scenario, args.bags, rtf=args.rtf, lockstep=args.lockstep,
                                 compose=args.compose, sched_policy=args.sched_policy)
        except RunError as exc:
            print(f"omni-humanoid bench: error: {exc}", file=sys.stderr)
            return EXIT_FAILED
    text = json.dumps(result, indent=2)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    if args.target == "odometry" and args.figure is not None:  # after the JSON is out
        from omni_humanoid_tools.analysis.figures import odometry_tracks_figure

        print(f"wrote {odometry_tracks_figure(result['tracks'], args.figure)}",
              file=sys.stderr)
    return EXIT_OK


def _add_bench(parser: argparse.ArgumentParser) -> None:
    """One sub-parser per target, so an option of another target is an error, not
    silently ignored."""
    targets = parser.add_subparsers(dest="target", required=True, metavar="TARGET")

    def target(name: str, help_text: str) -> argparse.ArgumentParser:
        child = targets.add_parser(name, help=help_text, description=help_text)
        child.add_argument("--out", type=Path, default=None, help="also write the JSON here")
        return child

    plant = target("plant", "the physics alone")
    plant.add_argument("--duration", type=float, default=10.0,
                       help="sim seconds (default 10)")
    plant.add_argument("--time-step", type=float, default=None,
                       help="physics step in s (default: the plant's default)")
    stack = target("stack", "a whole run: cores, real-time factor, loop rates, recorder")
    stack.add_argument("scenario", type=Path, nargs="?",
                       default=Path("config/scenarios/four_points.yaml"),
                       help="the scenario (default config/scenarios/four_points.yaml)")
    stack.add_argument("--rtf", type=float, default=DEFAULT_RTF,
                       help=f"plant real-time factor, 0 = unthrottled (default "
                            f"{DEFAULT_RTF:g})")
    stack.add_argument("--lockstep", action="store_true", help="run in lockstep")
    stack.add_argument("--compose", action="store_true",
                       help="every node but the recorder in one process")
    _add_sched_policy(stack)
    stack.add_argument("--bags", type=Path, default=Path("bags"),
                       help="folder for the run's bag (default: bags)")
    sweep = target("sweep", "sweep throughput: a fixed 6-run plan, runs per core-hour and "
                            "per wall-hour, start-up, route and summary costs")
    sweep.add_argument("--jobs", type=int, default=2, help="runs at once (default 2)")
    sweep.add_argument("--executor", choices=("local", "dask"), default="local",
                       help="local pool (default) or a local Dask cluster of --jobs workers")
    sweep.add_argument("--work", type=Path, default=Path("bags/bench_sweep"),
                       help="folder for the sweep, new (default: bags/bench_sweep)")
    recorder = target("recorder", "the recorder alone against a publisher")
    recorder.add_argument("--rate-hz", type=float, default=250.0,
                          help="publish rate per topic (default 250)")
    recorder.add_argument("--topics", type=int, default=10,
                          help="number of topics of the topic table (default 10)")
    recorder.add_argument("--duration", type=float, default=20.0,
                          help="wall seconds (default 20)")
    odometry = target("odometry", "the shipped odometry model against the plant, out of "
                                  "sample")
    odometry.add_argument("--routes", type=int, default=10,
                          help="number of random routes (default 10)")
    odometry.add_argument("--seed", type=int, default=0,
                          help="seed of the random routes (default 0)")
    odometry.add_argument("--jobs", type=int, default=2,
                          help="parallel plant processes (default 2)")
    odometry.add_argument("--figure", type=Path, default=None,
                          help="also draw the long tracks' lateral error (PNG)")


def _cmd_params(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.harness.node_table import (
        readme_for,
        readme_is_current,
        render_node_table,
        write_node_table,
    )
    from omni_humanoid_tools.harness.param_files import stale_param_files, write_param_files

    try:
        readme = readme_for(args.out, args.readme)
    except ValueError as exc:
        print(f"omni-humanoid params: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    table = render_node_table(list(SUBCOMMANDS))
    if args.check:
        stale = [str(args.out / name) for name in stale_param_files(args.out)]
        if readme is not None and not readme_is_current(readme, table):
            stale.append(f"{readme} (its node table)")
        for name in stale:
            print(f"{name} is not current: run omni-humanoid params", file=sys.stderr)
        return EXIT_FAILED if stale else EXIT_OK
    for path in write_param_files(args.out):
        print(f"wrote {path}")
    if readme is not None:
        try:
            write_node_table(readme, table)
        except ValueError as exc:
            print(f"omni-humanoid params: error: {readme}: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(f"wrote the node table of {readme}")
    return EXIT_OK


def _add_params(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("config"),
                        help="folder of the parameter files (default: config)")
    parser.add_argument("--readme", type=Path, default=None,
                        help="README whose node table block to write or check (default: the "
                             "README.md beside the --out folder, if it has the block)")
    parser.add_argument("--check", action="store_true",
                        help="only check that the files there are current (exit 1 if not)")


def _cmd_sweep(args: argparse.Namespace) -> int:
    from omni_humanoid_tools.harness.sweep import (
        FIGURE,
        PLAN_FILE,
        SUMMARY_JSON,
        SUMMARY_MD,
        SweepOptions,
        load_sweep_params,
        run_sweep,
        summarize,
    )

    out = args.summarize or args.out
    try:
        if args.summarize is not None:
            summaries = summarize(out)
        else:
            if args.jobs is None:
                from omni_humanoid_tools.harness.sweep_executors import runs_per_worker

                args.jobs = runs_per_worker()
            if min(args.routes, args.seeds, args.jobs) < 1:
                raise ScenarioError("--routes, --seeds and --jobs must be >= 1")
            if (out / PLAN_FILE).exists():
                raise ScenarioError(f"{out} already holds a sweep: pass another --out, or "
                                    f"--summarize {out} to summarise it again")
            params = load_sweep_params(args.params) if args.params is not None else {}
            try:
                options = SweepOptions(args.routes, args.seeds,
                                       tuple(dict.fromkeys(args.controllers)),
                                       args.route_seed, params, args.start_yaw)
            except ValueError as exc:
                raise ScenarioError(str(exc)) from exc
            executor = _sweep_executor(args)
            try:
                summaries = run_sweep(out, options, executor, compose=args.compose,
                                      keep_bags=args.bags == "all")
            finally:
                executor.close()
    except ScenarioError as exc:
        print(f"omni-humanoid sweep: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"interrupted: summarise the runs done with --summarize {out}", file=sys.stderr)
        return EXIT_FAILED
    print((out / SUMMARY_MD).read_text(encoding="utf-8"))
    print(f"wrote {out / SUMMARY_JSON}, {out / SUMMARY_MD} and {out / FIGURE}")
    return EXIT_FAILED if any(s.failed for s in summaries) else EXIT_OK


def _sweep_executor(args: argparse.Namespace) -> Executor:
    """The executor ``sweep`` runs on; ScenarioError for bad options."""
    from omni_humanoid_tools.harness.sweep_executors import DaskExecutor, LocalExecutor
    from omni_humanoid_tools.harness.sweep_task import netns_prefix

    prefix: list[str] = []
    if args.netns:
        found = netns_prefix()
        if found is None:
            print("notice: this machine permits no network namespace (unshare -rn); the "
                  "runs share its loopback, each on its own ROS_DOMAIN_ID", file=sys.stderr)
        else:
            prefix = found
    if args.scheduler is not None and args.executor != "dask":
        raise ScenarioError("--scheduler needs --executor dask")
    if args.executor == "dask":
        return DaskExecutor(args.scheduler, args.jobs, prefix=prefix)
    return LocalExecutor(args.jobs, prefix=prefix)


def _add_sweep(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--routes", type=int, default=10,
                        help="random routes (default 10)")
    parser.add_argument("--seeds", type=int, default=3,
                        help="noise seeds 0..S-1, each route run with each (default 3)")
    parser.add_argument("--controllers", nargs="+", choices=("cascade", "pid"),
                        default=["cascade", "pid"], help="default: cascade pid")
    parser.add_argument("--jobs", type=int, default=None,
                        help="runs at once, each its own `omni-humanoid run` (default: one "
                        "per core); with --executor dask and no --scheduler: the local "
                        "cluster's workers")
    parser.add_argument("--executor", choices=("local", "dask"), default="local",
                        help="where the runs go: this machine (default), or a Dask cluster "
                        "(docs/recording.md; needs requirements-distributed.lock)")
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                        help="with --executor dask: a running scheduler (default: start a "
                        "cluster of --jobs workers on 127.0.0.1)")
    parser.add_argument("--bags", choices=("all", "none"), default="all",
                        help="keep every run's bag (default), or only its run.log and "
                        "metrics.json (then --summarize cannot rebuild the summary)")
    parser.add_argument("--netns", action="store_true",
                        help="each run in a loopback-only network namespace of its own "
                        "(unshare -rn), where the machine permits one")
    parser.add_argument("--compose", action="store_true",
                        help="each run with --compose: faster, the same bags in lockstep")
    parser.add_argument("--route-seed", type=int, default=0,
                        help="seed of the random routes (default 0)")
    parser.add_argument("--start-yaw", type=float, default=0.0, metavar="DEG",
                        help="every route's initial yaw in odom, deg in [-180, 180] (default "
                        "0, the heading of the odometry calibration); the goals stay put")
    parser.add_argument("--params", type=Path, default=None,
                        help="YAML {node or /**: {param: value}} merged into every scenario")
    parser.add_argument("--out", type=Path, default=Path("bags/sweep"),
                        help="output folder, new (default: bags/sweep)")
    parser.add_argument("--summarize", type=Path, default=None, metavar="DIR",
                        help="run nothing: rebuild the summary of the sweep in DIR")


def _add_bag_dir(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag_dir", type=Path, help="a recorded bag directory")


def _add_compare(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag_dirs", type=Path, nargs="+", help="bag directories to compare")
    parser.add_argument(
        "--out", type=Path, default=None,
        help="overlay figure of every bag's path (PNG); default: none",
    )
    parser.add_argument(
        "--markdown", action="store_true",
        help="a Markdown table instead, one row per run, with how each failed run failed",
    )


@dataclass(frozen=True)
class Subcommand:
    """One subcommand: its help line, how it adds its arguments, and what it runs."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


#: Every subcommand; adding one is a ``_cmd_`` function and a line here.
SUBCOMMANDS: dict[str, Subcommand] = {
    "run": Subcommand(
        "run a scenario: start every node, send the goals, record, analyse", _add_run, _cmd_run
    ),
    "analyze": Subcommand(
        "metrics.json and figures/ of a recorded bag", _add_bag_dir, _cmd_analyze
    ),
    "compare": Subcommand(
        "side-by-side metrics of several bags (e.g. cascade vs pid)", _add_compare, _cmd_compare
    ),
    "recover": Subcommand(
        "make a bag whose recorder was killed readable again", _add_bag_dir, _cmd_recover
    ),
    "bench": Subcommand("performance benchmarks, as JSON", _add_bench, _cmd_bench),
    "params": Subcommand(
        "write config/*.yaml from the nodes' parameter declarations, and README.md's node "
        "table from the node registry", _add_params, _cmd_params
    ),
    "sweep": Subcommand(
        "random routes x noise seeds x controllers, run in lockstep, and their summary",
        _add_sweep, _cmd_sweep,
    ),
    "golden": Subcommand(
        "run the golden lockstep routes and rewrite test/golden/lockstep_metrics.json",
        golden.add_arguments, golden.run,
    ),
    "report": Subcommand(
        "docs/results.md and docs/performance.md from the records in docs/runs",
        report_command.add_arguments, report_command.run,
    ),
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="omni-humanoid", description="omni_humanoid harness: " + ", ".join(SUBCOMMANDS)
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, command in SUBCOMMANDS.items():
        child = sub.add_parser(name, help=command.help, description=command.help)
        command.add_arguments(child)
        child.set_defaults(func=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the subcommand, return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 for --help
        return int(exc.code or 0)
    try:
        return int(args.func(args))
    except BagInputError as exc:
        print(f"omni-humanoid {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
