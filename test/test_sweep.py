"""``omni-humanoid sweep`` without real runs: its plan, its ``--params``, its summary (on
synthetic bags), its argument handling, and the ROS_DOMAIN_IDs concurrent runs take."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import synthetic_bags as syn
import yaml
from synthetic_bags import write_synthetic_bag

from omni_humanoid_tools.analysis.sweep_summary import (
    Distribution,
    SweepRecord,
    controller_summaries,
    controller_summary,
    distribution,
    summary_json,
    summary_markdown,
)
from omni_humanoid_tools.errors import RunError, ScenarioError
from omni_humanoid_tools.harness import cli
from omni_humanoid_tools.harness.random_routes import random_routes
from omni_humanoid_tools.harness.run import domains_in_use, fresh_domain_id
from omni_humanoid_tools.harness.scenario import load_scenario, parse_scenario
from omni_humanoid_tools.harness.stack import node_overrides, node_set, run_params
from omni_humanoid_tools.harness.sweep import (
    FIGURE,
    PLAN_FILE,
    RUNS_DIR,
    SCENARIOS_DIR,
    SUMMARY_JSON,
    SUMMARY_MD,
    SweepOptions,
    SweepRun,
    load_sweep_params,
    plan_sweep,
    read_plan,
    summarize,
    write_plan,
)


def _record(run_id: str, controller: str, *, reached: int = 3, error: float | None = 0.005,
            time_s: float | None = 20.0, failure: str | None = None) -> SweepRecord:
    return SweepRecord(run_id, run_id.split("_s")[0], 0, controller,
                       ((1.0, 0.0), (1.0, 1.0), (0.0, 1.0)), reached, error,
                       None if error is None else 2 * error, time_s,
                       None if time_s is None else time_s / 16.0, failure)


# ------------------------------------------------------------------- the statistics


def test_distribution() -> None:
    d = distribution([float(v) for v in range(20, 0, -1)])
    assert d == Distribution(20, 10.5, 19.05, 20.0)
    assert distribution([3.0]) == Distribution(1, 3.0, 3.0, 3.0)
    assert distribution([]) is None


def test_controller_summary_takes_statistics_over_the_completed_runs() -> None:
    records = [
        _record("a_s0_cascade", "cascade", error=0.004, time_s=18.0),
        _record("a_s1_cascade", "cascade", error=0.006, time_s=22.0),
        _record("b_s0_cascade", "cascade", reached=1, error=0.050, time_s=5.0,
                failure="timeout: 1/3 reached"),
        _record("c_s0_cascade", "cascade", error=0.012, time_s=30.0,
                failure="false reach: goal 2 announced with a true error of 12.0 mm"),
        _record("a_s0_pid", "pid", reached=0, error=None, time_s=None,
                failure="never moved (peak speed 1.0 mm/s)"),
    ]
    cascade = controller_summary("cascade", records)
    assert (cascade.runs, cascade.completed, cascade.goals) == (4, 3, 12)
    assert cascade.goals_reached == 10
    # The timed-out run's 50 mm and 5 s are left out; the false reach is in (all announced).
    assert cascade.stats["max_final_error_m"] == distribution([0.004, 0.006, 0.012])
    assert cascade.stats["total_time_s"] == Distribution(3, 22.0, 29.2, 30.0)
    assert cascade.stats["time_ratio"] == distribution([18 / 16, 22 / 16, 30 / 16])
    assert [r.run_id for r in cascade.failed] == ["b_s0_cascade", "c_s0_cascade"]
    pid = controller_summary("pid", records)
    assert pid.completed == 0 and all(d is None for d in pid.stats.values())
    assert [s.controller for s in controller_summaries(records)] == ["cascade", "pid"]


def test_summary_markdown_and_json() -> None:
    records = [_record("a_s0_cascade", "cascade", error=0.004, time_s=18.0),
               _record("a_s0_pid", "pid", reached=2, failure="timeout: 2/3 reached")]
    summaries = controller_summaries(records)
    text = summary_markdown(summaries, "# Sweep")
    assert text.splitlines()[:9] == [
        "# Sweep",
        "",
        "| metric | cascade: median / p95 / worst | pid: median / p95 / worst |",
        "| --- | --- | --- |",
        "| worst true final error [mm] | 4.0 / 4.0 / 4.0 | - |",
        "| max cross-track [mm] | 8.0 / 8.0 / 8.0 | - |",
        "| route time [s] | 18.00 / 18.00 / 18.00 | - |",
        "| time / bound | 1.12 / 1.12 / 1.12 | - |",
        "| goals reached | 3/3 | 2/3 |",
    ]
    assert "| a_s0_pid | timeout: 2/3 reached |" in text
    data = json.loads(json.dumps(summary_json(summaries, records, {"routes": 1})))
    assert data["sweep"] == {"routes": 1}
    assert data["controllers"]["cascade"]["stats"]["max_final_error_m"] == {
        "n": 1, "median": 0.004, "p95": 0.004, "worst": 0.004}
    assert data["controllers"]["pid"]["failed"] == [
        {"run": "a_s0_pid", "failure": "timeout: 2/3 reached"}]
    assert [r["completed"] for r in data["runs"]] == [True, False]
    assert "None." in summary_markdown(controller_summaries(records[:1]), "# Sweep")


# ------------------------------------------------------------------- plan and --params


def test_params_file(tmp_path: Path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text('"/**": {reference_trajectory: true}\nposition_loop: {horizon_s: 0.6}\n')
    params = load_sweep_params(path)
    assert params == {"/**": {"reference_trajectory": True},
                      "position_loop": {"horizon_s": 0.6}}
    # /** reaches the nodes of each run that declare the parameter, nothing else.
    assert run_params(params, "cascade") == {
        "position_loop": {"reference_trajectory": True, "horizon_s": 0.6},
        "velocity_loop": {"reference_trajectory": True},
        "acceleration_loop": {"reference_trajectory": True},
    }
    assert run_params(params, "pid") == {"pid_baseline": {"reference_trajectory": True}}
    every = run_params({"/**": {"lockstep": True}}, "pid")
    assert every == {node: {"lockstep": True} for node in ["recorder", *node_set("pid")]}
    path.write_text("")
    assert load_sweep_params(path) == {}


def test_a_scenarios_params_for_every_node_reach_the_nodes_that_declare_them() -> None:
    """A scenario's ``/**`` block works as the sweep's (it was once ignored without a
    word), also for the lockstep command rate the plant waits for."""
    four_points = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "four_points.yaml"
    data = yaml.safe_load(four_points.read_text())
    data["params"] = {"/**": {"reference_trajectory": True, "acceleration_rate_hz": 200.0},
                      "fusion_observer": {"odometry_lag_compensation": True}}
    overrides = node_overrides(parse_scenario(data), Path("bag"), 1.0, lockstep=True)
    for node in ("position_loop", "velocity_loop", "acceleration_loop"):
        assert overrides[node]["reference_trajectory"] is True
        assert overrides[node]["acceleration_rate_hz"] == 200.0
    assert "reference_trajectory" not in overrides["fusion_observer"]
    assert overrides["fusion_observer"]["odometry_lag_compensation"] is True
    assert overrides["plant"]["lockstep_command_rate_hz"] == 200.0
    for params, message in (({"planner": {"a": 1}}, "params: unknown node 'planner'"),
                            ({"imu": {"seeed": 1}}, "params: imu has no parameter 'seeed'")):
        data["params"] = params
        with pytest.raises(ScenarioError, match=message):
            parse_scenario(data)


@pytest.mark.parametrize(("text", "message"), [
    ("position_loop: [1, 2]", "expected {node: {param: value}}"),
    ("- 1\n", "expected {node: {param: value}}"),
    ("planner: {a: 1}", "unknown node 'planner' (known: /**, acceleration_loop,"),
    ("position_loop: {horizon: 1}", "position_loop has no parameter 'horizon'"),
    ('"/**": {no_such_parameter: 1}', "/** has no parameter 'no_such_parameter'"),
    ("a: [1\nb: 2", "is not valid YAML"),
])
def test_bad_params_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_sweep_params(path)
    assert message in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_sweep_params(tmp_path / "missing.yaml")


def test_default_plan_and_its_files(tmp_path: Path) -> None:
    options = SweepOptions(10, 3, ("cascade", "pid"), 0,
                           {"/**": {"reference_trajectory": True}})
    runs = plan_sweep(options)
    assert len(runs) == 60 and len({r.run_id for r in runs}) == 60
    assert [r.run_id for r in runs[:3]] == [
        "sweep_r00_s0_cascade", "sweep_r00_s0_pid", "sweep_r00_s1_cascade"]
    routes = random_routes(10, 0)
    for run in runs:
        route = routes[int(run.route[-2:])]
        assert run.scenario.goals == route.goals and run.scenario.timeout == route.timeout
        assert run.scenario.params == run_params(options.params, run.scenario.controller)
    assert {r.scenario.seed for r in runs} == {0, 1, 2}
    write_plan(tmp_path, options, runs)
    plan, read = read_plan(tmp_path)
    assert read == runs  # the scenario files read back to the same scenarios
    assert plan["routes"] == 10 and plan["box_m"] == 2.5 and plan["segment_m"] == [0.4, 2.0]
    assert load_scenario(tmp_path / SCENARIOS_DIR / "sweep_r07_s2_pid.yaml").seed == 2
    with pytest.raises(ValueError, match="at least one"):
        plan_sweep(dataclasses.replace(options, seeds=0))
    assert {r.scenario.initial_pose for r in runs} == {(0.0, 0.0, 0.0)}


def test_a_start_yaw_turns_every_route_in_place(tmp_path: Path) -> None:
    options = SweepOptions(3, 1, ("cascade",), 0, {}, start_yaw_deg=45.0)
    runs = plan_sweep(options)
    level = plan_sweep(dataclasses.replace(options, start_yaw_deg=0.0))
    for run, at_zero in zip(runs, level, strict=True):
        assert run.scenario.initial_pose == pytest.approx((0.0, 0.0, math.pi / 4.0))
        assert run.scenario.goals == at_zero.scenario.goals  # the goals stay in odom
    write_plan(tmp_path, options, runs)
    plan, read = read_plan(tmp_path)
    assert plan["start_yaw_deg"] == 45.0 and read == runs
    for bad in (181.0, math.nan):
        with pytest.raises(ValueError, match="start yaw"):
            plan_sweep(dataclasses.replace(options, start_yaw_deg=bad))


def test_cli_argument_handling(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Bad input exits 2 with one line on stderr, before anything is planned or run."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("position_loop: {no_such: 1}\n")
    out = tmp_path / "out"
    assert cli.main(["sweep", "--params", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("omni-humanoid sweep: error: --params ")
    assert "no parameter 'no_such'" in err and not out.exists()
    assert cli.main(["sweep", "--routes", "0", "--out", str(out)]) == 2
    assert "must be >= 1" in capsys.readouterr().err and not out.exists()
    assert cli.main(["sweep", "--controllers", "mpc"]) == 2
    assert cli.main(["sweep", "--start-yaw", "200", "--out", str(out)]) == 2
    assert "start yaw must be within" in capsys.readouterr().err and not out.exists()
    out.mkdir()
    (out / PLAN_FILE).write_text("runs: []\n")
    assert cli.main(["sweep", "--out", str(out)]) == 2
    assert "already holds a sweep" in capsys.readouterr().err
    assert cli.main(["sweep", "--summarize", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"no readable {PLAN_FILE}" in err


# ------------------------------------------------------------------- the summary of bags


def test_summarize_rebuilds_the_summary_from_the_bags(tmp_path: Path) -> None:
    options = SweepOptions(1, 2, ("cascade", "pid"))
    route = dataclasses.replace(random_routes(1, 0)[0], goals=syn.GOALS)
    runs = [SweepRun("sweep_r00", dataclasses.replace(
                route, name=f"sweep_r00_s{seed}", seed=seed, controller=controller))
            for seed in (0, 1) for controller in ("cascade", "pid")]
    write_plan(tmp_path, options, runs)
    runs_dir = tmp_path / RUNS_DIR
    stamp = "20260101T000000Z"
    write_synthetic_bag(runs_dir / "sweep_r00_s0_cascade" / f"sweep_r00_s0_cascade_{stamp}",
                        controller="cascade")
    write_synthetic_bag(runs_dir / "sweep_r00_s0_pid" / f"sweep_r00_s0_pid_{stamp}",
                        controller="pid", lateral=(0.05, 0.04), use_path=True)
    (runs_dir / "sweep_r00_s1_cascade").mkdir()  # started, but left no bag
    summaries = summarize(tmp_path, progress=lambda line: None)
    assert [s.controller for s in summaries] == ["cascade", "pid"]
    data = json.loads((tmp_path / SUMMARY_JSON).read_text())
    cascade, pid = data["controllers"]["cascade"], data["controllers"]["pid"]
    assert (cascade["runs"], cascade["completed"], cascade["goals_reached"]) == (2, 1, 2)
    worst = cascade["stats"]["max_final_error_m"]
    assert worst["n"] == 1 and worst["worst"] == pytest.approx(0.006175, abs=1e-6)
    assert cascade["stats"]["max_deviation_m"]["median"] == pytest.approx(0.03, abs=1e-12)
    assert cascade["stats"]["total_time_s"]["median"] == pytest.approx(19.6, abs=1e-9)
    assert cascade["failed"] == [{"run": "sweep_r00_s1_cascade", "failure":
                                  f"no bag recorded (see {runs_dir / 'sweep_r00_s1_cascade'}"
                                  "/run.log)"}]
    # The cancelled goal of the pid bag is no failure; the run never started is.
    assert pid["completed"] == 1 and pid["failed"] == [
        {"run": "sweep_r00_s1_pid", "failure": "not run"}]
    assert pid["stats"]["max_deviation_m"]["worst"] == pytest.approx(0.05, abs=1e-12)
    text = (tmp_path / SUMMARY_MD).read_text()
    assert text.startswith("# Sweep: 1 random routes x 2 noise seeds x cascade, pid (4 runs)")
    assert "| max cross-track [mm] | 30.0 / 30.0 / 30.0 | 50.0 / 50.0 / 50.0 |" in text
    assert "| runs that reached every goal | 1/2 | 1/2 |" in text
    pixels = matplotlib.image.imread(tmp_path / FIGURE)
    assert pixels.shape[0] > 800 and pixels.shape[1] > 1200
    assert np.std(pixels[..., :3]) > 0.05


# ------------------------------------------------------------------- ROS_DOMAIN_IDs

# Ids no DDS domain can have: only their lock files and environments are looked at.
IDS = [100_001, 100_002, 100_003]


def test_concurrent_runs_take_different_domains(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OMNI_HUMANOID_DOMAIN_ID", raising=False)
    taken = {fresh_domain_id(IDS[:2], tmp_path), fresh_domain_id(IDS[:2], tmp_path)}
    assert taken == set(IDS[:2])
    with pytest.raises(RunError, match="no free ROS_DOMAIN_ID among 2"):
        fresh_domain_id(IDS[:2], tmp_path)
    # Another process holding a domain's lock keeps it, whatever the random order.
    holder = subprocess.Popen([sys.executable, "-c", (
        "import fcntl, os, sys, time\n"
        f"fd = os.open({str(tmp_path / '200001.lock')!r}, os.O_RDWR | os.O_CREAT)\n"
        "fcntl.flock(fd, fcntl.LOCK_EX)\nprint('locked', flush=True)\ntime.sleep(60)\n")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "locked\n"
        assert fresh_domain_id([200_001, 200_002], tmp_path) == 200_002
    finally:
        holder.kill()
        holder.wait()
    monkeypatch.setenv("OMNI_HUMANOID_DOMAIN_ID", "42")
    assert fresh_domain_id(IDS[:2], tmp_path) == 42


def test_domains_named_by_other_processes_are_skipped(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OMNI_HUMANOID_DOMAIN_ID", raising=False)
    env = dict(os.environ, ROS_DOMAIN_ID="300001")
    graph = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], env=env)
    try:
        deadline = time.monotonic() + 10.0
        while 300_001 not in domains_in_use() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert 300_001 in domains_in_use()
        assert fresh_domain_id([300_001, 300_002], tmp_path) == 300_002
    finally:
        graph.kill()
        graph.wait()


@pytest.mark.parametrize("path", sorted(
    (Path(__file__).resolve().parents[1] / "config" / "sweep").glob("*.yaml")),
    ids=lambda p: p.name)
def test_every_shipped_sweep_params_file_names_real_nodes_and_parameters(path: Path) -> None:
    assert load_sweep_params(path)  # ScenarioError for a misspelt node or parameter
