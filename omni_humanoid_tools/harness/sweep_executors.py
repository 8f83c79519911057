"""Where a sweep's runs execute: this machine's pool, or a Dask cluster.

Both executors take the sweep's :class:`~sweep_task.RunTask` list and hand each finished
:class:`~sweep_task.RunOutcome` to ``on_done`` as it arrives. Their results are the same:
in lockstep a run does not depend on where it ran (docs/recording.md "Where the runs
go").

- :class:`LocalExecutor` (``--executor local``, the default): ``jobs`` runs at a time,
  each a child process of this one, written straight into ``runs/<id>/``. It needs no
  extra dependency.
- :class:`DaskExecutor` (``--executor dask``): every run is a task on a Dask cluster,
  either one started here on 127.0.0.1 (``jobs`` workers) or the scheduler at
  ``--scheduler tcp://HOST:PORT``. A worker runs the task in a temporary folder of its
  own, computes the record there and returns the run folder packed; the driver unpacks
  it into ``runs/<id>/``. Each task takes one unit of the workers' ``runs`` resource, so a
  worker holds only as many runs at once as it declares (:func:`runs_per_worker`).

Ctrl-C cancels the runs not yet started and stops the running ones with SIGINT (they
keep what they recorded); then KeyboardInterrupt is raised again. A run that fails is a
result. A Dask worker that dies during a run loses it: the scheduler gives the task to
another worker once (``allowed-failures`` 1 on a cluster started here), the outcome says
so (``attempt`` 2), and a task whose second worker dies too is recorded as failed.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import os
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

from omni_humanoid_tools.errors import ScenarioError
from omni_humanoid_tools.harness import sweep_task
from omni_humanoid_tools.harness.sweep_task import RunOutcome, RunTask

OnDone = Callable[[RunOutcome], None]
#: The Dask resource a run takes one unit of.
RUN_RESOURCE = "runs"
#: Cores one lockstep run keeps busy when it runs alone (a composed four_points run here:
#: 1.29 cores while its route ran; docs/performance.md).
CORES_PER_RUN = 1.0
#: How long the driver waits for a scheduler before it gives up (s).
CONNECT_TIMEOUT_S = 10.0
#: The message when Dask is not installed.
INSTALL_HINT = ("--executor dask needs dask and distributed: pip install -r "
                "requirements-distributed.lock (or pip install '.[distributed]')")


class Executor(Protocol):
    """What runs a sweep's tasks (``LocalExecutor``, ``DaskExecutor``)."""

    def run(self, out_dir: Path, tasks: Sequence[RunTask], on_done: OnDone) -> None:
        """Run every task, its output in ``out_dir/runs/<id>/``; ``on_done`` gets each
        outcome as it finishes; KeyboardInterrupt once the running ones stopped."""

    def describe(self) -> str:
        """Where the runs go, for the progress line."""

    def close(self) -> None:
        """Release what the executor holds (a cluster it started)."""


def runs_per_worker(cores: int | None = None) -> int:
    """Runs a worker should hold at once on ``cores`` cores (default: this machine's):
    one per :data:`CORES_PER_RUN`, at least one."""
    cores = cores or os.cpu_count() or 1
    return max(1, int(cores // CORES_PER_RUN))


def tasks_folder(out_dir: Path, task: RunTask) -> Path:
    """A run's folder in the sweep: ``runs/<id>/``."""
    return out_dir / "runs" / task.run_id


class LocalExecutor:
    """``jobs`` runs at a time on this machine, each writing into ``runs/<id>/``."""

    def __init__(self, jobs: int, *, prefix: Sequence[str] = ()) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")
        self.jobs = jobs
        self.prefix = tuple(prefix)

    def describe(self) -> str:
        """``N at a time here``."""
        return f"this machine, {self.jobs} at a time"

    def close(self) -> None:
        """Nothing to release."""

    def run(self, out_dir: Path, tasks: Sequence[RunTask], on_done: OnDone) -> None:
        """Run every task; ``on_done`` gets each outcome in the driver's thread."""
        stop = threading.Event()
        with concurrent.futures.ThreadPoolExecutor(self.jobs) as pool:
            futures = {pool.submit(sweep_task.execute_run, task, tasks_folder(out_dir, task),
                                   should_stop=stop.is_set, prefix=self.prefix): task
                       for task in tasks}
            pending = set(futures)
            try:
                while pending:
                    # A timeout, so that Ctrl-C reaches this thread between waits.
                    done, pending = concurrent.futures.wait(
                        pending, timeout=sweep_task.POLL_S,
                        return_when=concurrent.futures.FIRST_COMPLETED)
                    for future in done:
                        on_done(future.result())
            except KeyboardInterrupt:
                stop.set()
                for future in pending:
                    future.cancel()
                concurrent.futures.wait(pending)
                raise


def _dask_task(task: RunTask, stop_event: str, prefix: Sequence[str]) -> RunOutcome:
    """The task a Dask worker runs: :func:`sweep_task.execute_run` in a temporary folder,
    the folder packed, the attempt counted (a run whose worker died is run again)."""
    import tempfile

    from distributed import Event, Variable, get_worker

    attempts = Variable(f"{stop_event}-{task.run_id}-attempts")
    try:
        attempt = int(attempts.get(timeout=0.5)) + 1
    except TimeoutError:
        attempt = 1
    attempts.set(attempt)
    stop = Event(stop_event)
    with tempfile.TemporaryDirectory(prefix="omni_humanoid_sweep_") as tmp:
        outcome = sweep_task.execute_run(task, Path(tmp) / task.run_id,
                                         should_stop=stop.is_set, pack=True,
                                         worker=get_worker().address, prefix=prefix)
    outcome.attempt = attempt
    return outcome


class DaskExecutor:
    """Every run a task on a Dask cluster (module docstring).

    Args:
        scheduler: ``tcp://HOST:PORT`` of a running scheduler; None: start a cluster of
            ``workers`` processes on 127.0.0.1 here, each holding one run at a time.
        workers: the local cluster's worker count.
        prefix: a command prefix for every run (``sweep_task.netns_prefix``).

    It connects at once (a scheduler that cannot be reached fails here, within
    :data:`CONNECT_TIMEOUT_S`, before anything is planned); :meth:`close` disconnects.

    Raises:
        ScenarioError: Dask is not installed (:data:`INSTALL_HINT`), or the scheduler
            address is bad or unreachable.
    """

    def __init__(self, scheduler: str | None, workers: int, *,
                 prefix: Sequence[str] = ()) -> None:
        try:
            import distributed  # noqa: F401
        except ImportError as exc:
            raise ScenarioError(INSTALL_HINT) from exc
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.scheduler = scheduler
        self.workers = workers
        self.prefix = tuple(prefix)
        self._client, self._cluster = self._connect()

    def describe(self) -> str:
        """The scheduler, or the local cluster."""
        return (f"the Dask scheduler {self.scheduler}" if self.scheduler else
                f"a local Dask cluster of {self.workers} workers on 127.0.0.1")

    def _connect(self) -> tuple[Any, Any]:
        """A client, and the local cluster it runs on (None with a scheduler)."""
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler is None:
            with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
                cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                       processes=True, host="127.0.0.1",
                                       dashboard_address=None,
                                       resources={RUN_RESOURCE: 1})
            return Client(cluster), cluster
        try:
            return Client(self.scheduler, timeout=CONNECT_TIMEOUT_S), None
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"bad scheduler address {self.scheduler}: "
                                f"{' '.join(str(exc).split())}") from exc
        except OSError as exc:  # TimeoutError included
            raise ScenarioError(f"cannot reach the scheduler {self.scheduler} within "
                                f"{CONNECT_TIMEOUT_S:g} s: {' '.join(str(exc).split())}"
                                ) from exc

    def run(self, out_dir: Path, tasks: Sequence[RunTask], on_done: OnDone) -> None:
        """Run every task on the cluster; ``on_done`` gets each outcome, unpacked into
        ``runs/<id>/`` first."""
        from distributed import Event, as_completed
        from distributed.scheduler import KilledWorker

        client = self._client
        stop_name = f"omni-humanoid-sweep-{uuid.uuid4().hex}"
        stop = Event(stop_name, client=client)
        by_key = {}
        for task in tasks:
            future = client.submit(_dask_task, task, stop_name, self.prefix,
                                   key=f"{stop_name}-{task.run_id}", pure=False,
                                   resources={RUN_RESOURCE: 1})
            by_key[future.key] = (future, task)
        futures = [f for f, _ in by_key.values()]
        try:
            for future in as_completed(futures):
                task = by_key[future.key][1]
                try:
                    outcome = future.result()
                except KilledWorker as exc:
                    outcome = _lost(task, f"the worker died twice running it ({exc})")
                sweep_task.unpack_outcome(outcome, tasks_folder(out_dir, task))
                on_done(outcome)
        except KeyboardInterrupt:
            stop.set()
            client.cancel([f for f in futures if f.status == "pending"
                           and not _is_running(client, f)])
            deadline = time.monotonic() + sweep_task.STOP_TIMEOUT_S
            for future in futures:
                if future.status == "pending" and time.monotonic() < deadline:
                    # Stopping: only the wait matters, not the result.
                    with contextlib.suppress(Exception):
                        future.result(timeout=max(0.1, deadline - time.monotonic()))
            raise

    def close(self) -> None:
        """Disconnect, and stop the local cluster if this started one."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _is_running(client: Any, future: Any) -> bool:
    """True if the scheduler has ``future``'s task processing on a worker."""
    def processing(dask_scheduler: Any, key: str) -> bool:
        state = dask_scheduler.tasks.get(key)
        return state is not None and state.state == "processing"

    return bool(client.run_on_scheduler(processing, key=future.key))


def _lost(task: RunTask, reason: str) -> RunOutcome:
    """The outcome of a task no worker finished."""
    record = dataclasses.replace(sweep_task.record_from_bag(
        task.run_id, task.route, task.scenario_text, Path("/nonexistent")), failure=reason)
    return RunOutcome(task.run_id, -1, record, reason.encode() + b"\n", None, 0.0, "none",
                      attempt=2)
