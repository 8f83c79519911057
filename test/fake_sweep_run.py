"""A stand-in for ``omni-humanoid run`` in the sweep executor tests (no ROS).

``python fake_sweep_run.py SCENARIO OUT MODE``: ``ok`` writes the synthetic run's bag (of
the scenario's controller) into ``OUT/<name>_<controller>_<stamp>/``, analyses it (its
metrics.json, as a real run's own analysis writes, without the figures) and exits 0;
``fail`` prints a line and exits 1 with no bag; ``hang`` prints a line and waits for
SIGINT, then exits 130.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

import yaml
from synthetic_bags import write_synthetic_bag

from omni_humanoid_tools.analysis.metrics import compute_metrics
from omni_humanoid_tools.analysis.report import METRICS_FILE, json_ready
from omni_humanoid_tools.analysis.run_data import load_run


def main() -> int:
    scenario, out, mode = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
    data = yaml.safe_load(scenario.read_text())
    print(f"fake run of {data['name']} ({mode})", flush=True)
    if mode == "fail":
        return 1
    if mode == "hang":
        signal.signal(signal.SIGINT, lambda *_: sys.exit(130))
        while True:
            time.sleep(0.05)
    bag_dir = out / f"{data['name']}_{data['controller']}_20260101T000000Z"
    write_synthetic_bag(bag_dir, controller=data["controller"])
    metrics = json_ready(compute_metrics(load_run(bag_dir)))
    (bag_dir / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
