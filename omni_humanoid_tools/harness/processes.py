"""The child processes of one run: started with their parameter files, stopped in order.

Each node runs as its own process (its console script's module under ``python -m``), in
its own session, with its log in a file; stopping sends SIGINT, then SIGTERM after
:data:`STOP_GRACE_S`, then SIGKILL, so none is left behind.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO

from omni_humanoid_tools.errors import RunError
from omni_humanoid_tools.node_registry import NODES

DISTRIBUTION = "omni_humanoid"
COMPOSED_MODULE = "omni_humanoid_tools.harness.composed"
#: Seconds each stop signal is given before the next one (SIGINT -> SIGTERM -> SIGKILL).
STOP_GRACE_S = 5.0


def node_module(executable: str) -> str:
    """The module behind a node's executable (its console script; node_registry)."""
    info = NODES.get(executable)
    if info is None:
        raise RunError(f"no executable {executable!r} in the {DISTRIBUTION} package")
    return info.module


class ProcessGroup:
    """Child processes of one run, each in its own session, with logs to files."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: list[IO[bytes]] = []

    def start(self, executable: str, params_files: list[Path], *, niceness: int = 0,
              composed: list[str] | None = None) -> None:
        """Start ``executable`` with ``--ros-args --params-file ...``.

        ``niceness`` > 0 lowers its CPU priority (the recorder: it buffers, the loops
        cannot wait). ``composed``: instead, run these nodes in one process under the name
        ``executable`` (``omni_humanoid_tools.harness.composed``).
        """
        module = COMPOSED_MODULE if composed else node_module(executable)
        cmd = [sys.executable, "-m", module, *(composed or []), "--ros-args"]
        for path in params_files:
            cmd += ["--params-file", str(path)]
        log = (self.log_dir / f"{executable}.log").open("wb")
        self._logs.append(log)
        proc = subprocess.Popen(
            cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
            preexec_fn=stop_with_parent)
        if niceness:
            os.setpriority(os.PRIO_PROCESS, proc.pid, niceness)
        self.procs[executable] = proc

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time (user + system) each live process has used so far; Linux only."""
        ticks = os.sysconf("SC_CLK_TCK")
        usage: dict[str, float] = {}
        for name, proc in self.procs.items():
            try:
                fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            usage[name] = (int(fields[11]) + int(fields[12])) / ticks
        return usage

    def dead(self) -> dict[str, int]:
        """Processes that have exited, with their exit codes."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self, names: list[str]) -> dict[str, str]:
        """Stop ``names`` together: SIGINT, SIGTERM after 5 s, SIGKILL after 5 s more.

        Returns how each process ended ('exited N', 'SIGTERM', 'SIGKILL').
        """
        outcome: dict[str, str] = {}
        pending = {n: self.procs[n] for n in names if n in self.procs}
        for sig, label in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM"),
                           (signal.SIGKILL, "SIGKILL")):
            for name, proc in list(pending.items()):
                if proc.poll() is not None:
                    outcome[name] = f"exited {proc.returncode}"
                    del pending[name]
                    continue
                _signal_group(proc, sig)
            deadline = time.monotonic() + STOP_GRACE_S
            while pending and time.monotonic() < deadline:
                for name, proc in list(pending.items()):
                    if proc.poll() is not None:
                        outcome[name] = f"{label}, exit {proc.returncode}"
                        del pending[name]
                time.sleep(0.05)
            if not pending:
                break
        for name, proc in pending.items():  # only after SIGKILL's grace: report it
            outcome[name] = f"still running after SIGKILL (pid {proc.pid})"
        return outcome

    def close_logs(self) -> None:
        """Close every log file."""
        for log in self._logs:
            log.close()


#: prctl option: the signal a process gets when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1


def stop_with_parent() -> None:
    """In a child, before it runs (``preexec_fn``): SIGTERM when the process that started
    it dies, so that a node whose harness was killed (or lost track of it: a signal
    during the start) stops instead of running on unowned, and a run whose Dask worker
    was killed stops its nodes (Linux's PR_SET_PDEATHSIG; a no-op elsewhere)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _signal_group(proc: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)
