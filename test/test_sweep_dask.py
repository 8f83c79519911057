"""Sweeps on Dask (harness/sweep_executors.py), on 127.0.0.1 only: real lockstep runs of
a one-goal route on a cluster of two worker processes, against the local pool; a killed
worker; Ctrl-C; an unreachable scheduler. Skipped where Dask is not installed
(requirements-distributed.lock, which `make venv` installs)."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from omni_humanoid_tools.harness import golden, sweep_executors
from omni_humanoid_tools.harness.scenario import parse_scenario
from omni_humanoid_tools.harness.sweep import (
    SweepOptions,
    SweepRun,
    run_dir_of,
    run_plan,
    write_plan,
    write_summary,
)
from omni_humanoid_tools.harness.sweep_executors import DaskExecutor, LocalExecutor

pytest.importorskip("distributed", reason="Dask is not installed "
                    "(pip install -r requirements-distributed.lock)")

pytestmark = pytest.mark.integration

CLI = [sys.executable, "-m", "omni_humanoid_tools.harness.cli"]
#: One diagonal goal with sensor noise: a few seconds of sim time per run.
SHORT = {"name": "sweep_r00_s0", "goals": [[0.4, 0.25]], "tolerance": 0.01, "timeout": 30.0,
         "seed": 0, "sensor_noise": "default"}


def short_runs() -> list[SweepRun]:
    scenario = parse_scenario(SHORT)
    return [SweepRun("sweep_r00", dataclasses.replace(scenario, controller=c))
            for c in ("cascade", "pid")]


def processes_with(marker: str) -> list[int]:
    """The pids whose environment holds ``marker``, but this process and the
    multiprocessing resource tracker that the local cluster started in it (it lives as
    long as this process)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if marker.encode() in (entry / "environ").read_bytes() and (
                    b"resource_tracker" not in (entry / "cmdline").read_bytes()):
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def gone(marker: str, within_s: float = 30.0) -> bool:
    """True once no process holds ``marker``: a stopped run's harness stops its nodes
    (SIGINT, then SIGTERM and SIGKILL after 5 s each), so it may take a few seconds."""
    deadline = time.monotonic() + within_s
    while processes_with(marker):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.2)
    return True


def test_two_workers_give_the_records_of_the_local_pool(tmp_path: Path) -> None:
    """The same 2-run plan on the local pool and on a 2-worker cluster (one run slot
    each): identical records and route metrics; each worker ran one run."""
    runs = short_runs()
    results = {}
    for name in ("local", "dask"):
        out = tmp_path / name
        write_plan(out, SweepOptions(1, 1, ("cascade", "pid")), runs)
        executor = LocalExecutor(2) if name == "local" else DaskExecutor(None, 2)
        lines: list[str] = []
        try:
            records = run_plan(out, runs, executor, progress=lines.append, compose=True)
        finally:
            executor.close()
        metrics = [golden.route_metrics(json.loads(
            (run_dir_of(out, r) / "metrics.json").read_text()), run_dir_of(out, r))
                   for r in runs]
        write_summary(out, records)
        results[name] = (records, metrics, lines)
    (local, local_metrics, _), (dask, dask_metrics, lines) = results["local"], results["dask"]
    # In lockstep a run ends where its sim time says, so the summaries are the same file.
    assert (tmp_path / "local" / "summary.json").read_bytes() == (
        tmp_path / "dask" / "summary.json").read_bytes()
    assert [r.reached for r in dask] == [1, 1] and all(r.failure is None for r in dask)
    assert dask == local
    # The whole metrics.json but the bag's name, and the bag's message count per topic.
    assert local_metrics == dask_metrics
    workers = {line.split(" wall on ")[1].rstrip(")") for line in lines}
    assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)


def test_a_worker_killed_mid_run_is_retried_once_and_reported(tmp_path: Path) -> None:
    runs = short_runs()[:1]
    write_plan(tmp_path, SweepOptions(1, 1, ("cascade",)), runs)
    marker = f"OMNI_TEST_{uuid.uuid4().hex}"
    os.environ[marker] = "1"  # inherited by the workers and their runs
    try:
        executor = DaskExecutor(None, 2)
        killed: list[int] = []

        def kill_the_first_worker_running_it() -> None:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not killed:
                for pid in processes_with(marker):
                    try:
                        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
                        parent = int(Path(f"/proc/{pid}/stat").read_text().split()[3])
                    except OSError:
                        continue
                    if b"harness.cli\0run" in cmdline:
                        time.sleep(1.0)  # mid-run
                        os.kill(parent, signal.SIGKILL)
                        killed.append(parent)
                        return
                time.sleep(0.1)

        killer = threading.Thread(target=kill_the_first_worker_running_it)
        killer.start()
        lines: list[str] = []
        try:
            records = run_plan(tmp_path, runs, executor, progress=lines.append,
                               compose=True)
        finally:
            killer.join()
            executor.close()
    finally:
        del os.environ[marker]
    assert killed, "no run started"
    assert records[0].reached == 1 and records[0].failure is None
    assert len(lines) == 1 and "run again after its first worker died" in lines[0]
    write_summary(tmp_path, records)
    assert json.loads((tmp_path / "summary.json").read_text())["retried"] == [
        "sweep_r00_s0_cascade"]
    assert "## Runs run again" in (tmp_path / "summary.md").read_text()
    assert gone(marker), processes_with(marker)


def test_ctrl_c_stops_every_run_and_leaves_no_process(tmp_path: Path) -> None:
    marker = f"OMNI_TEST_{uuid.uuid4().hex}"
    env = dict(os.environ, **{marker: "1"})
    out = tmp_path / "sweep"
    driver = subprocess.Popen([*CLI, "sweep", "--routes", "1", "--seeds", "1", "--executor",
                               "dask", "--jobs", "2", "--compose", "--out", str(out)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
    deadline = time.monotonic() + 60
    started = 0
    while time.monotonic() < deadline and started < 2:
        started = sum(b"harness.cli\0run" in Path(f"/proc/{pid}/cmdline").read_bytes()
                      for pid in processes_with(marker) if Path(f"/proc/{pid}").exists())
        time.sleep(0.2)
    assert started == 2, "the runs did not start"
    time.sleep(2.0)
    driver.send_signal(signal.SIGINT)
    output, _ = driver.communicate(timeout=90)
    assert driver.returncode == 1, output[-2000:]
    assert "interrupted: summarise the runs done with --summarize" in output
    assert gone(marker), output[-2000:]


def test_an_unreachable_scheduler_fails_within_the_timeout_with_one_line(
        tmp_path: Path) -> None:
    start = time.monotonic()
    proc = subprocess.run([*CLI, "sweep", "--routes", "1", "--seeds", "1", "--executor",
                           "dask", "--scheduler", "tcp://127.0.0.1:9", "--out",
                           str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert time.monotonic() - start < sweep_executors.CONNECT_TIMEOUT_S + 8.0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "omni-humanoid sweep: error: cannot reach the scheduler tcp://127.0.0.1:9 within 10 s")
    assert not (tmp_path / "s").exists()


def test_a_malformed_scheduler_address_is_one_line(tmp_path: Path) -> None:
    proc = subprocess.run([*CLI, "sweep", "--routes", "1", "--seeds", "1", "--executor",
                           "dask", "--scheduler", "tcp://127.0.0.1:port", "--out",
                           str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "omni-humanoid sweep: error: bad scheduler address tcp://127.0.0.1:port: "), lines
    assert not (tmp_path / "s").exists()
