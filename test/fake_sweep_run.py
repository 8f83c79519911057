"""A stand-in for ``omni-humanoid run`` in the sweep executor tests (no ROS).

``python fake_sweep_run.py SCENARIO OUT MODE``: ``ok`` writes the synthetic run's bag (of
the scenario's controller) into ``OUT/<name>_<controller>_<stamp>/`` and exits 0 (a
sweep's run writes no analysis: the task makes it); ``fail`` prints a line and exits 1
with no bag; ``hang`` prints a line and waits for SIGINT, then exits 130; ``ifaces``
prints the network interfaces it sees and exits 1 with no bag.
"""

from __future__ import annotations

import signal
import socket
import sys
import time
from pathlib import Path

import yaml
from synthetic_bags import write_synthetic_bag


def main() -> int:
    scenario, out, mode = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
    data = yaml.safe_load(scenario.read_text())
    print(f"fake run of {data['name']} ({mode})", flush=True)
    if mode == "fail":
        return 1
    if mode == "ifaces":
        print("interfaces:", " ".join(sorted(name for _, name in socket.if_nameindex())))
        return 1
    if mode == "hang":
        signal.signal(signal.SIGINT, lambda *_: sys.exit(130))
        while True:
            time.sleep(0.05)
    bag_dir = out / f"{data['name']}_{data['controller']}_20260101T000000Z"
    write_synthetic_bag(bag_dir, controller=data["controller"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
