"""The golden lockstep routes: exact metrics of a few routes, kept in one file.

Lockstep runs repeat bit for bit, so :data:`GOLDEN_FILE` holds the metrics of the routes
in :data:`VARIANTS` as they are today, and test_closed_loop.py compares its own runs of
the same routes with it (:func:`differences`). A change that moves any of them fails
there until ``omni-humanoid golden`` writes the file again, and the diff of that file
shows what moved. A lockstep run ends at a sim time its scenario fixes
(docs/lockstep.md#the-end), so the whole record is kept: the metrics but the bag's name
(it holds the wall-clock time of the run), and the bag's message count per topic
(:data:`BAG_MESSAGES`; /diagnostics, whose reports follow the wall clock, left out).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from omni_humanoid_ros.topics import DIAGNOSTICS
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.errors import RunError
from omni_humanoid_tools.report.command import ROOT

#: The file, relative to the repository.
GOLDEN_FILE = Path("test") / "golden" / "lockstep_metrics.json"
#: Metric keys that depend on the wall clock (module docstring): the bag's name.
TAIL_KEYS = frozenset({"bag"})
#: The key of the bag's per-topic message counts in the golden file.
BAG_MESSAGES = "bag_messages"
#: Relative and absolute tolerance of a number against the golden file. Lockstep runs on
#: one machine repeat exactly; the margin only covers a JSON round trip.
RELATIVE_TOLERANCE = 1e-9
ABSOLUTE_TOLERANCE = 1e-12
#: The flags of every golden run.
LOCKSTEP_FLAGS = ("--lockstep", "--rtf", "0", "--compose")

#: Route name -> changes to config/scenarios/four_points.yaml.
VARIANTS: dict[str, dict[str, Any]] = {
    "cascade": {"sensor_noise": "none"},
    "cascade_noisy": {"sensor_noise": "default"},
    "pid": {"sensor_noise": "none", "controller": "pid"},
    "yaw30": {"sensor_noise": "none", "goals": [[1.0, 0.5], [2.0, 2.0]],
              "initial_pose": {"x": 0.0, "y": 0.0, "yaw": math.radians(30.0)}},
    "reference": {"sensor_noise": "default",
                  "params": {node: {"reference_trajectory": True}
                             for node in ("position_loop", "velocity_loop")}},
}


def write_variant(root: Path, name: str, folder: Path) -> Path:
    """The scenario file of variant ``name``, written into ``folder``."""
    data = yaml.safe_load((root / "config" / "scenarios" / "four_points.yaml").read_text())
    data.update(name=f"golden_{name}", **VARIANTS[name])
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"golden_{name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def route_metrics(metrics: Mapping[str, Any], bag_dir: Path) -> dict[str, Any]:
    """``metrics`` (the metrics.json of the bag ``bag_dir``) without :data:`TAIL_KEYS`,
    with the bag's message count per topic but /diagnostics (:data:`BAG_MESSAGES`)."""
    with BagReader(bag_dir) as bag:
        counts = {t: n for t, n in bag.message_counts().items() if t != DIAGNOSTICS.name}
    return {**{k: v for k, v in metrics.items() if k not in TAIL_KEYS}, BAG_MESSAGES: counts}


def differences(expected: Any, actual: Any, where: str = "") -> list[str]:
    """Where ``actual`` differs from ``expected`` beyond the tolerances, one line each."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        out = [f"{where}.{k}: missing" for k in expected if k not in actual]
        out += [f"{where}.{k}: not in the golden file" for k in actual if k not in expected]
        for key in expected.keys() & actual.keys():
            out += differences(expected[key], actual[key], f"{where}.{key}")
        return out
    if isinstance(expected, list) and isinstance(actual, list):
        if len(expected) != len(actual):
            return [f"{where}: {len(actual)} items, golden {len(expected)}"]
        return [d for i, (e, a) in enumerate(zip(expected, actual, strict=True))
                for d in differences(e, a, f"{where}[{i}]")]
    numbers = (int, float)
    if (isinstance(expected, numbers) and isinstance(actual, numbers)
            and not isinstance(expected, bool) and not isinstance(actual, bool)):
        if math.isclose(expected, actual, rel_tol=RELATIVE_TOLERANCE,
                        abs_tol=ABSOLUTE_TOLERANCE):
            return []
        return [f"{where}: {actual!r}, golden {expected!r}"]
    return [] if expected == actual else [f"{where}: {actual!r}, golden {expected!r}"]


def load_golden(root: Path) -> dict[str, Any]:
    """The golden file's routes, by variant name."""
    data: dict[str, Any] = json.loads((root / GOLDEN_FILE).read_text(encoding="utf-8"))
    return data


def make_golden(root: Path, work: Path) -> Path:
    """Run every variant in lockstep (as ``omni-humanoid run`` does) and write the file."""
    routes = {}
    for name in VARIANTS:
        scenario = write_variant(root, name, work)
        out = work / name
        cli = [sys.executable, "-m", "omni_humanoid_tools.harness.cli", "run", str(scenario),
               *LOCKSTEP_FLAGS, "--out", str(out)]
        print(f"golden: {name}", flush=True)
        subprocess.run(cli, cwd=root, check=False)
        runs = sorted(p for p in out.iterdir() if (p / "metrics.json").is_file())
        if not runs:
            raise RunError(f"golden: {name} left no metrics.json in {out}")
        routes[name] = route_metrics(json.loads((runs[-1] / "metrics.json").read_text()),
                                     runs[-1])
    path = root / GOLDEN_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(routes, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    return path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``golden`` subcommand's arguments: ``[--work DIR]``."""
    parser.add_argument("--work", type=Path, default=Path("bags") / "golden",
                        help="folder for the runs (default: bags/golden)")


def run(args: argparse.Namespace) -> int:
    """``omni-humanoid golden``: run every route and rewrite the golden file; 0 on success."""
    print(f"wrote {make_golden(ROOT, args.work.resolve())}")
    return 0
