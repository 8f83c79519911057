"""Stored run records (``docs/runs/*.json``): the only source of the generated result pages.

A record holds what one entry of :data:`PLAN` measured: a run's ``metrics.json`` (with the
failure line of ``compare --markdown``), a sweep's ``summary.json``, or the JSON of one or
more ``bench`` runs, plus the command that made it, the commit and the date. The pages of
:mod:`omni_humanoid_tools.report.pages` are written from these files alone, so every number
in them can be traced to a file in the repository and regenerated with
``omni-humanoid report``.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from omni_humanoid_tools.errors import BagInputError

#: Where the records live, relative to the repository.
RUNS_DIR = Path("docs") / "runs"
KINDS = ("run", "sweep", "bench")
_LOCKSTEP = ("--lockstep", "--rtf", "0", "--compose")


@dataclass(frozen=True)
class PlanEntry:
    """One measurement of the report: its record name, kind and ``omni-humanoid`` command.

    ``{out}`` in ``argv`` stands for the folder (runs, sweeps) or JSON file (benchmarks)
    the command writes; a benchmark is repeated ``repeat`` times.
    """

    name: str
    kind: str
    argv: tuple[str, ...]
    repeat: int = 1

    @property
    def command(self) -> str:
        """The command as a user types it."""
        return " ".join(["omni-humanoid", *self.argv])


def _ablation_entries(root: Path) -> list[PlanEntry]:
    files = sorted((root / "config" / "ablation").glob("*.yaml"))
    files += sorted((root / "config" / "ablation" / "leave_one_out").glob("*.yaml"))
    return [PlanEntry(f"ablation_{f.stem}" if f.parent.name == "ablation" else f.stem, "run",
                      ("run", str(f.relative_to(root)), *_LOCKSTEP, "--out", "{out}"))
            for f in files]


def plan(root: Path) -> tuple[PlanEntry, ...]:
    """Every measurement of ``omni-humanoid report --make``, in the order it makes them."""
    four = "config/scenarios/four_points.yaml"
    reference = "config/scenarios/four_points_reference.yaml"
    runs = [PlanEntry(f"four_points_{c}", "run", ("run", four, *_LOCKSTEP, "--controller", c,
                                                   "--out", "{out}")) for c in ("cascade", "pid")]
    runs += [PlanEntry(f"four_points_reference_{c}", "run",
                       ("run", reference, *_LOCKSTEP, "--controller", c, "--out", "{out}"))
             for c in ("cascade", "pid")]
    sweeps = [PlanEntry("sweep", "sweep", ("sweep", "--compose", "--out", "{out}")),
              PlanEntry("sweep_reference", "sweep", ("sweep", "--compose", "--params",
                                                     "config/sweep/reference.yaml", "--out",
                                                     "{out}"))]
    benches = [PlanEntry("bench_stack", "bench", ("bench", "stack", "--out", "{out}"), 5),
               PlanEntry("bench_stack_lockstep", "bench",
                         ("bench", "stack", "--lockstep", "--rtf", "0", "--out", "{out}"), 3),
               PlanEntry("bench_plant", "bench", ("bench", "plant", "--out", "{out}"), 5),
               PlanEntry("bench_recorder", "bench", ("bench", "recorder", "--out", "{out}"), 3),
               PlanEntry("bench_sweep", "bench",
                         ("bench", "sweep", "--work", "{out}.sweep", "--out", "{out}"))]
    return (*runs, *sweeps, *_ablation_entries(root), *benches)


@dataclass(frozen=True)
class Record:
    """One stored measurement."""

    name: str
    kind: str
    command: str
    commit: str
    date: str
    data: Any

    def to_json(self) -> str:
        """The file's text: sorted keys, two-space indent, one newline at the end."""
        body = {"name": self.name, "kind": self.kind, "command": self.command,
                "commit": self.commit, "date": self.date, "data": self.data}
        return json.dumps(body, indent=2, sort_keys=True) + "\n"


def _run_data(run_dir: Path) -> dict[str, Any]:
    from omni_humanoid_tools.analysis.failure import classify_failure, run_envelope
    from omni_humanoid_tools.analysis.run_data import load_run

    path = run_dir / "metrics.json"
    if not path.is_file():
        raise BagInputError(f"{run_dir}: no metrics.json (run `omni-humanoid analyze` first)")
    metrics: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    metrics["failure"] = classify_failure(metrics, run_envelope(load_run(run_dir), run_dir))
    return metrics


def record_data(kind: str, paths: list[Path]) -> Any:
    """What a record of ``kind`` keeps from ``paths`` (one run or sweep folder, or the
    JSON files of the repeats of one benchmark).

    Raises:
        BagInputError: a path is not of that kind, in one line.
    """
    if kind == "run":
        return _run_data(paths[0])
    if kind == "sweep":
        summary = paths[0] / "summary.json"
        if not summary.is_file():
            raise BagInputError(f"{paths[0]}: no summary.json (not a finished sweep)")
        return json.loads(summary.read_text(encoding="utf-8"))
    if kind == "bench":
        try:
            return [json.loads(p.read_text(encoding="utf-8")) for p in paths]
        except (OSError, json.JSONDecodeError) as exc:
            raise BagInputError(f"not a bench JSON file: {exc}") from exc
    raise BagInputError(f"unknown record kind {kind!r} (known: {', '.join(KINDS)})")


def _commit(root: Path) -> str:
    out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=10", "HEAD"],
                         capture_output=True, text=True, check=False)
    return out.stdout.strip() or "unknown"


def store(entry: PlanEntry, paths: list[Path], root: Path, commit: str | None = None) -> Path:
    """Write the record of ``entry`` measured in ``paths`` to ``root/docs/runs``.

    ``commit`` names the code that made the measurement; by default ``root``'s HEAD.
    """
    record = Record(entry.name, entry.kind, entry.command, commit or _commit(root),
                    datetime.now(UTC).strftime("%Y-%m-%d"), record_data(entry.kind, paths))
    out = root / RUNS_DIR / f"{entry.name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(record.to_json(), encoding="utf-8")
    return out


def load_records(runs_dir: Path) -> dict[str, Record]:
    """Every record in ``runs_dir``, by name.

    Raises:
        BagInputError: a file that is not a record, naming it and what is wrong.
    """
    records = {}
    for path in sorted(runs_dir.glob("*.json")):
        try:
            body = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise BagInputError(f"{path}: not a JSON record: {exc}") from exc
        if not isinstance(body, Mapping):
            raise BagInputError(f"{path}: not a JSON object")
        missing = sorted({"name", "kind", "command", "commit", "date", "data"} - set(body))
        if missing:
            raise BagInputError(f"{path}: missing key {missing[0]!r}")
        if body["kind"] not in KINDS or body["name"] != path.stem:
            raise BagInputError(f"{path}: kind {body['kind']!r} / name {body['name']!r} "
                                "do not match the file")
        records[path.stem] = Record(**{k: body[k] for k in
                                       ("name", "kind", "command", "commit", "date", "data")})
    return records
