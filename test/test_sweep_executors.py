"""A sweep run as a task, and the executors (harness/sweep_task.py, sweep_executors.py).

The unit tests replace ``omni-humanoid run`` with test/fake_sweep_run.py (a synthetic bag,
no ROS). The integration tests run real lockstep runs of a one-goal route: on the local
pool and on a Dask cluster of two workers on 127.0.0.1, whose records must agree.
"""

from __future__ import annotations

import io
import json
import os
import sys
import tarfile
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from omni_humanoid_tools.errors import BagInputError, ScenarioError
from omni_humanoid_tools.harness import cli, sweep_executors, sweep_task
from omni_humanoid_tools.harness.scenario import load_scenario
from omni_humanoid_tools.harness.sweep import (
    RUNS_DIR,
    SUMMARY_JSON,
    SweepOptions,
    SweepRun,
    run_plan,
    summarize,
    write_plan,
    write_summary,
)
from omni_humanoid_tools.harness.sweep_executors import LocalExecutor
from omni_humanoid_tools.harness.sweep_task import RunOutcome, RunTask

HERE = Path(__file__).resolve().parent
FAKE = HERE / "fake_sweep_run.py"
SCENARIO = {"name": "sweep_r00_s0", "goals": [[1.0, 0.0], [1.0, 1.0]], "tolerance": 0.01,
            "timeout": 30.0, "seed": 0, "sensor_noise": "default"}


def fake_runs(monkeypatch: pytest.MonkeyPatch, modes: dict[str, str]) -> None:
    """``omni-humanoid run`` replaced by the fake, its mode per scenario name+controller."""
    def command(scenario_path: Path, folder: Path, *, compose: bool) -> list[str]:
        data = yaml.safe_load(scenario_path.read_text())
        return [sys.executable, str(FAKE), str(scenario_path), str(folder),
                modes[f"{data['name']}_{data['controller']}"]]
    monkeypatch.setattr(sweep_task, "run_command", command)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get(
        "PYTHONPATH", "")]))


def task(controller: str = "cascade", **changes: Any) -> RunTask:
    text = yaml.safe_dump({**SCENARIO, "controller": controller})
    return RunTask(f"sweep_r00_s0_{controller}", "sweep_r00", text, **changes)


def test_a_task_returns_its_record_log_metrics_and_packed_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake_runs(monkeypatch, {"sweep_r00_s0_cascade": "ok"})
    outcome = sweep_task.execute_run(task(), tmp_path / "w" / "run", pack=True)
    assert outcome.code == 0 and outcome.attempt == 1
    # The run's own line, then the metrics the task appended (as `run` prints them).
    first, summary = outcome.log.decode().split("\n", 1)
    assert first == "fake run of sweep_r00_s0 (ok)"
    assert summary.startswith("sweep_r00_s0_cascade_20260101T000000Z: 2/2 goals reached")
    assert outcome.metrics is not None and outcome.metrics["reached_count"] == 2
    record = outcome.record
    assert (record.run_id, record.route, record.controller, record.reached, record.failure) \
        == ("sweep_r00_s0_cascade", "sweep_r00", "cascade", 2, None)
    assert record.max_final_error_m == outcome.metrics["max_final_error_m"]
    # The driver rebuilds the folder: the same files, byte for byte.
    unpacked = tmp_path / "driver" / "runs" / "sweep_r00_s0_cascade"
    sweep_task.unpack_outcome(outcome, unpacked)
    source = tmp_path / "w" / "run"
    names = sorted(str(p.relative_to(source)) for p in source.rglob("*") if p.is_file())
    assert names == sorted(str(p.relative_to(unpacked)) for p in unpacked.rglob("*")
                           if p.is_file())
    assert all((source / n).read_bytes() == (unpacked / n).read_bytes() for n in names)
    assert any(n.endswith(".mcap") for n in names) and "run.log" in names


def test_without_bags_only_the_log_and_metrics_stay(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    fake_runs(monkeypatch, {"sweep_r00_s0_cascade": "ok"})
    folder = tmp_path / "run"
    outcome = sweep_task.execute_run(task(keep_bag=False), folder, pack=True)
    assert outcome.archive is None and outcome.record.reached == 2
    assert sorted(p.name for p in folder.iterdir()) == ["metrics.json", "run.log"]
    driver = tmp_path / "driver"
    sweep_task.unpack_outcome(outcome, driver)
    assert json.loads((driver / "metrics.json").read_text()) == outcome.metrics
    assert (driver / "run.log").read_bytes() == outcome.log


def test_a_failed_run_is_a_result(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake_runs(monkeypatch, {"sweep_r00_s0_pid": "fail"})
    outcome = sweep_task.execute_run(task("pid"), tmp_path / "run")
    assert outcome.code == 1 and outcome.metrics is None
    assert outcome.record.failure == f"no bag recorded (see {tmp_path / 'run' / 'run.log'})"


def test_a_stop_request_interrupts_the_run(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    fake_runs(monkeypatch, {"sweep_r00_s0_cascade": "hang"})
    start = time.monotonic()
    outcome = sweep_task.execute_run(task(), tmp_path / "run",
                                     should_stop=lambda: time.monotonic() - start > 1.0)
    assert outcome.code == sweep_task.EXIT_INTERRUPTED
    assert time.monotonic() - start < 5.0
    assert outcome.record.failure is not None


def test_a_run_in_its_own_network_namespace_sees_only_the_loopback(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    prefix = sweep_task.netns_prefix()
    if prefix is None:
        pytest.skip("this machine permits no network namespace (unshare -rn)")
    fake_runs(monkeypatch, {"sweep_r00_s0_cascade": "ifaces"})
    outcome = sweep_task.execute_run(task(), tmp_path / "run", prefix=prefix)
    assert outcome.log.decode().splitlines()[1] == "interfaces: lo"


def test_an_archive_that_leaves_its_folder_is_refused(tmp_path: Path) -> None:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        info = tarfile.TarInfo("../escaped")
        info.size = 1
        tar.addfile(info, io.BytesIO(b"x"))
    outcome = RunOutcome("r", 0, _record(), b"", None, 0.0, "w",
                         archive=buffer.getvalue())
    with pytest.raises(BagInputError, match="run r: bad archive"):
        sweep_task.unpack_outcome(outcome, tmp_path / "runs" / "r")
    assert not (tmp_path / "runs" / "escaped").exists()


def _record() -> Any:
    return sweep_task.record_from_bag("r", "route", yaml.safe_dump(SCENARIO), Path("/none"))


def test_the_records_the_tasks_return_summarise_as_the_bags_do(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The summary from the tasks' records equals the one --summarize rebuilds from the
    bags; a failed run is in both."""
    fake_runs(monkeypatch, {"sweep_r00_s0_cascade": "ok", "sweep_r00_s0_pid": "fail"})
    scenario = load_scenario(_scenario_file(tmp_path))
    runs = [SweepRun("sweep_r00", scenario.__class__(**{**scenario.__dict__,
                                                        "controller": c}))
            for c in ("cascade", "pid")]
    write_plan(tmp_path, SweepOptions(1, 1, ("cascade", "pid")), runs)
    lines: list[str] = []
    records = run_plan(tmp_path, runs, LocalExecutor(2), progress=lines.append)
    assert [r.run_id for r in records] == ["sweep_r00_s0_cascade", "sweep_r00_s0_pid"]
    assert sorted(line.split(":")[0] for line in lines) == [
        "run 1/2  sweep_r00 seed 0 cascade", "run 2/2  sweep_r00 seed 0 pid"]
    write_summary(tmp_path, records)
    from_tasks = (tmp_path / SUMMARY_JSON).read_text()
    summarize(tmp_path, progress=lambda line: None)
    assert (tmp_path / SUMMARY_JSON).read_text() == from_tasks
    failed = json.loads(from_tasks)["controllers"]["pid"]["failed"]
    assert failed == [{"run": "sweep_r00_s0_pid", "failure": "no bag recorded (see "
                       f"{tmp_path / RUNS_DIR / 'sweep_r00_s0_pid' / 'run.log'})"}]


def _scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "sweep_r00_s0.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    return path


def test_dask_missing_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ScenarioError) as raised:
        sweep_executors.DaskExecutor(None, 1)
    assert str(raised.value) == sweep_executors.INSTALL_HINT


def test_runs_per_worker_follows_the_cores() -> None:
    assert [sweep_executors.runs_per_worker(n) for n in (1, 2, 16)] == [1, 2, 16]


def test_scheduler_without_dask_executor_is_refused(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["sweep", "--routes", "1", "--seeds", "1", "--scheduler",
                     "tcp://127.0.0.1:1", "--out", str(tmp_path / "s")])
    assert code == 2
    assert capsys.readouterr().err == ("omni-humanoid sweep: error: --scheduler needs "
                                       "--executor dask\n")
    assert not (tmp_path / "s").exists()
