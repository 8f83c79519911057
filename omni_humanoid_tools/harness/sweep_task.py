"""One run of a sweep as a task: a scenario's text in, a result record out.

:func:`execute_run` is the whole body of one sweep run, so that any executor can run it
(``sweep_executors.py``: today's local pool, or a Dask worker on another machine). It
writes the scenario into a private file, runs ``omni-humanoid run --lockstep --rtf 0``
on it as a child process with its output in ``run.log``, and computes the summary's
record from the bag where the run was recorded, so the analysis costs the worker, not
the driver. It returns a :class:`RunOutcome`: the record, the exit code, the log and the
run's metrics.json, and, when asked (a run recorded on another machine), the run folder
packed as a gzipped tar for the driver to unpack into ``runs/<id>/``
(:func:`unpack_outcome`), exactly where a local run writes it.

A failed run (exit 1, a timeout, a node death) is a result like any other: its record
says how it failed. Only the death of the process that runs the task loses it, which the
executor handles.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from omni_humanoid_tools.analysis.failure import classify_failure, run_envelope
from omni_humanoid_tools.analysis.figures import write_figures
from omni_humanoid_tools.analysis.metrics import compute_metrics
from omni_humanoid_tools.analysis.report import (
    FIGURES_DIR,
    METRICS_FILE,
    format_metrics,
    json_ready,
)
from omni_humanoid_tools.analysis.run_data import load_run
from omni_humanoid_tools.analysis.sweep_summary import SweepRecord
from omni_humanoid_tools.errors import BagInputError
from omni_humanoid_tools.harness.processes import stop_with_parent
from omni_humanoid_tools.harness.scenario import parse_scenario

#: The run's output, in its folder.
RUN_LOG = "run.log"
#: Wall time a run is given to stop after it is asked to (s).
STOP_TIMEOUT_S = 60.0
#: Interval between checks of the running process and of the stop request (s).
POLL_S = 0.5
#: Exit code recorded for a run stopped before it finished (the shell's for SIGINT).
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class RunTask:
    """One run of a sweep, as any machine can run it.

    Attributes:
        run_id: ``<route>_s<seed>_<controller>``, the run's folder under ``runs/``.
        route: the route's name.
        scenario_text: the run's scenario file, as written into the sweep's
            ``scenarios/`` (``harness/scenario.py`` reads it).
        compose: run the nodes with ``--compose``.
        keep_bag: keep the run directory (bag, params.yaml, figures); False: only
            run.log and metrics.json stay, in ``runs/<id>/`` (``sweep --bags none``).
    """

    run_id: str
    route: str
    scenario_text: str
    compose: bool = False
    keep_bag: bool = True


@dataclass
class RunOutcome:
    """What a task returns.

    Attributes:
        run_id: the task's.
        code: the run's exit code (:data:`EXIT_INTERRUPTED` if it was stopped).
        record: the summary's record of the run.
        log: the run's output (``run.log``).
        metrics: its metrics.json, None without one.
        wall_s: the run's wall time on the machine that ran it (s).
        worker: which process ran it (host:pid for a local run, the worker's address).
        attempt: 1, or 2 when the first worker died running it.
        archive: the run folder as a gzipped tar, if it was asked for.
        cpu_s: CPU seconds of the run's process and its nodes.
        record_cpu_s: CPU seconds the summary record took, where the run ran.
        startup_s: wall time until the run's graph was up (s), None if it never was.
    """

    run_id: str
    code: int
    record: SweepRecord
    log: bytes
    metrics: dict[str, Any] | None
    wall_s: float
    worker: str
    attempt: int = 1
    archive: bytes | None = None
    cpu_s: float = 0.0
    record_cpu_s: float = 0.0
    startup_s: float | None = None


def run_dir_in(folder: Path) -> Path | None:
    """The newest run directory (one with a metadata.yaml) in ``folder``, or None."""
    found = sorted(p.parent for p in folder.glob("*/metadata.yaml"))
    return found[-1] if found else None


def record_from_bag(run_id: str, route: str, scenario_text: str, folder: Path
                    ) -> SweepRecord:
    """The summary's record of one run from the bag in ``folder`` (its ``runs/<id>/``);
    a record that says what failed when there is no bag or it cannot be analysed."""
    return _analysed(run_id, route, scenario_text, folder, write=False)[0]


def _analysed(run_id: str, route: str, scenario_text: str, folder: Path, *, write: bool
              ) -> tuple[SweepRecord, dict[str, Any] | None]:
    """The record and the metrics of the run in ``folder``, its bag read once; with
    ``write``, also its metrics.json and figures/ (what ``run`` writes after a run)."""
    scenario = parse_scenario(yaml.safe_load(scenario_text), source=run_id)
    base = SweepRecord(run_id, route, scenario.seed, scenario.controller, scenario.goals, 0,
                       None, None, None, None, None)
    run_dir = run_dir_in(folder)
    if run_dir is None:
        failure = (f"no bag recorded (see {folder / RUN_LOG})" if folder.is_dir()
                   else "not run")
        return dataclasses.replace(base, failure=failure), None
    try:
        data = load_run(run_dir)
    except BagInputError as exc:
        return dataclasses.replace(base, failure=f"no analysis: {exc}"), None
    metrics = json_ready(compute_metrics(data))
    if write:
        (run_dir / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + "\n",
                                            encoding="utf-8")
        write_figures(data, metrics, run_dir / FIGURES_DIR)
    record = dataclasses.replace(
        base, reached=int(metrics["reached_count"]),
        max_final_error_m=metrics["max_final_error_m"],
        max_deviation_m=metrics["max_deviation_m"], total_time_s=metrics["total_time_s"],
        time_ratio=metrics["time_ratio"],
        failure=classify_failure(metrics, run_envelope(data, run_dir)))
    return record, metrics


def netns_prefix() -> list[str] | None:
    """The command prefix that runs a process in a new loopback-only network namespace
    (``unshare -rn``, then the loopback brought up), or None where this machine does not
    permit one (no user namespaces, or no ``unshare``/``ip``)."""
    try:
        probe = subprocess.run(["unshare", "-rn", "ip", "link", "set", "lo", "up"],
                               capture_output=True, timeout=10, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if probe.returncode != 0:
        return None
    return ["unshare", "-rn", "sh", "-c", 'ip link set lo up && exec "$@"', "netns"]


def run_command(scenario_path: Path, folder: Path, *, compose: bool) -> list[str]:
    """The ``omni-humanoid run`` command of one sweep run."""
    return [sys.executable, "-m", "omni_humanoid_tools.harness.cli", "run",
            str(scenario_path), "--lockstep", "--rtf", "0", "--out", str(folder),
            "--no-analysis", *(["--compose"] if compose else [])]


def execute_run(task: RunTask, folder: Path, *, should_stop: Callable[[], bool] = lambda: False,
                pack: bool = False, worker: str | None = None,
                prefix: Sequence[str] = ()) -> RunOutcome:
    """Run ``task`` with its output in ``folder`` (created); returns its outcome.

    ``should_stop`` is polled every :data:`POLL_S`; once it returns True the run gets
    SIGINT (it stops its nodes and keeps what it recorded) and :data:`STOP_TIMEOUT_S` to
    exit, then SIGKILL. ``pack``: also return the folder as a gzipped tar (unless the
    task keeps no bag). ``prefix``: a command prefix (:func:`netns_prefix`).
    """
    folder.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="omni_humanoid_task_") as tmp:
        scenario_path = Path(tmp) / f"{task.run_id}.yaml"
        scenario_path.write_text(task.scenario_text, encoding="utf-8")
        with (folder / RUN_LOG).open("wb") as log:
            # Its own session: a Ctrl-C at the terminal reaches the driver only, which
            # passes it on once through ``should_stop``.
            process = subprocess.Popen(
                [*prefix, *run_command(scenario_path, folder, compose=task.compose)],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                preexec_fn=stop_with_parent)
            code, cpu_s = _wait(process, should_stop)
    # The run wrote no analysis (--no-analysis): it is made here, with the record, from
    # one reading of the bag, as ``run`` itself would write it.
    record_cpu0 = time.thread_time()
    record, metrics = _analysed(task.run_id, task.route, task.scenario_text, folder,
                                write=True)
    record_cpu_s = time.thread_time() - record_cpu0
    run_dir = run_dir_in(folder)
    if metrics is not None:
        with (folder / RUN_LOG).open("a", encoding="utf-8") as log_text:
            log_text.write(format_metrics(metrics) + "\n")
    if not task.keep_bag and run_dir is not None:
        shutil.rmtree(run_dir)
        if metrics is not None:
            (folder / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + "\n")
    log_bytes = (folder / RUN_LOG).read_bytes()
    return RunOutcome(task.run_id, code, record, log_bytes, metrics, time.monotonic() - start,
                      worker or f"{socket.gethostname()}:{os.getpid()}",
                      archive=pack_folder(folder) if pack and task.keep_bag else None,
                      cpu_s=cpu_s, record_cpu_s=record_cpu_s, startup_s=startup_s(log_bytes))


def _wait(process: subprocess.Popen[bytes], should_stop: Callable[[], bool]
          ) -> tuple[int, float]:
    """The exit code of ``process`` and the CPU seconds it and the descendants it waited
    for (its nodes) used, stopping it once ``should_stop()``."""
    stopping_since: float | None = None
    while True:
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid:
            process.returncode = os.waitstatus_to_exitcode(status)
            code = EXIT_INTERRUPTED if stopping_since is not None else process.returncode
            return code, usage.ru_utime + usage.ru_stime
        if stopping_since is None and should_stop():
            process.send_signal(signal.SIGINT)
            stopping_since = time.monotonic()
        elif (stopping_since is not None
              and time.monotonic() - stopping_since > STOP_TIMEOUT_S):
            process.kill()
        time.sleep(POLL_S if stopping_since is None else 0.05)


def startup_s(log: bytes) -> float | None:
    """How long the run's graph took to come up (s), from its log's "graph up after" line.

    Example:
        >>> startup_s(b"graph up after 2.4 s; sending goals")
        2.4
    """
    found = re.search(rb"graph up after ([0-9.]+) s", log)
    return float(found.group(1)) if found else None


def pack_folder(folder: Path) -> bytes:
    """``folder``'s contents as a gzipped tar (paths relative to it)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for path in sorted(folder.rglob("*")):
            tar.add(path, arcname=str(path.relative_to(folder)), recursive=False)
    return buffer.getvalue()


def unpack_outcome(outcome: RunOutcome, folder: Path) -> None:
    """Rebuild a run's ``runs/<id>/`` in ``folder`` from its outcome: the packed run folder
    if it came with one, else its run.log (and metrics.json beside it, if any).

    Raises:
        BagInputError: the archive holds a path outside ``folder``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    if outcome.archive is None:
        (folder / RUN_LOG).write_bytes(outcome.log)
        if outcome.metrics is not None:
            (folder / METRICS_FILE).write_text(json.dumps(outcome.metrics, indent=2) + "\n")
        return
    with tarfile.open(fileobj=io.BytesIO(outcome.archive), mode="r:gz") as tar:
        try:
            tar.extractall(folder, filter="data")
        except tarfile.FilterError as exc:
            raise BagInputError(f"run {outcome.run_id}: bad archive: {exc}") from exc
