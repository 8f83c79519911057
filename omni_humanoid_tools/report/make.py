"""``omni-humanoid report --make``: make the measurements of the plan and store them.

Each entry's command runs as its own ``omni-humanoid`` process, exactly as a user types it
(:attr:`PlanEntry.command`), into a work folder; its record then goes to ``docs/runs``.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from omni_humanoid_tools.errors import RunError
from omni_humanoid_tools.report.records import PlanEntry, store

CLI = (sys.executable, "-m", "omni_humanoid_tools.harness.cli")


def _newest_dir(folder: Path) -> Path:
    dirs = sorted((p for p in folder.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime)
    if not dirs:
        raise RunError(f"{folder}: the command made no run folder")
    return dirs[-1]


def make_entry(entry: PlanEntry, work: Path, root: Path) -> Path:
    """Run ``entry`` in ``work`` (from ``root``, the repository) and store its record.

    Raises:
        RunError: the command failed to produce what the record needs.
    """
    out = work / entry.name
    if entry.kind == "sweep":
        if out.exists():
            raise RunError(f"{out} exists: a sweep needs a new folder")
        out.parent.mkdir(parents=True, exist_ok=True)
    else:
        out.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(entry.repeat):
        target = out / f"{i}.json" if entry.kind == "bench" else out
        argv = [a.replace("{out}", str(target)) for a in entry.argv]
        proc = subprocess.run([*CLI, *argv], cwd=root, check=False)
        # A run that misses a goal exits 1 and is still a result (the ablation's first rows).
        if proc.returncode not in (0, 1):
            raise RunError(f"{entry.command}: exit {proc.returncode}")
        paths.append(_newest_dir(out) if entry.kind == "run" else target)
    return store(entry, paths, root)


def make(entries: Sequence[PlanEntry], work: Path, root: Path,
         progress: Callable[[str], None] = print) -> list[Path]:
    """Make every entry in turn; returns the record files written."""
    written = []
    for i, entry in enumerate(entries, 1):
        progress(f"report: {i}/{len(entries)} {entry.command}")
        written.append(make_entry(entry, work, root))
    return written
