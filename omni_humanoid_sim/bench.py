"""Physics benchmark: how fast :class:`MecanumPlant` steps on its own (no ROS).

``bench_plant`` drives the base on a curve (all four wheels turning, so every roller
takes its turn on the floor) and reports steps per second and the real-time factor.
``python -m omni_humanoid_sim.bench [--duration S] [--time-step S]`` prints the JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from omni_humanoid_core.kinematics import BaseKinematics
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_sim.config import DEFAULT_TIME_STEP_S, PlantSettings
from omni_humanoid_sim.physics import MecanumPlant

#: Body twist driven during the benchmark: (vx m/s, vy m/s, wz rad/s).
BENCH_TWIST = (0.3, 0.15, 0.4)


def bench_plant(duration_s: float = 10.0, time_step: float = DEFAULT_TIME_STEP_S, *,
                solver_iterations: int | None = None,
                robot_config: str | None = None) -> dict[str, Any]:
    """Step the plant for ``duration_s`` of sim time and time it.

    Args:
        duration_s: simulated time to run (s).
        time_step: physics step (s).
        solver_iterations: constraint-solver iterations (default: the plant's default).
        robot_config: robot.yaml path (default: the package's).

    Returns:
        A JSON-able dict: ``steps_per_s`` (physics steps per wall second),
        ``real_time_factor`` (sim s per wall s), ``real_time_factor_cpu`` (sim s per CPU s
        of this process: what the machine could do if not shared), the settings, and the
        distance driven as a sanity check that the robot moved.

    Raises:
        ValueError: for a non-positive or infinite duration or an invalid step.
    """
    if not 0.0 < duration_s < math.inf:
        raise ValueError(f"duration_s must be positive and finite, got {duration_s}")
    cfg = load_robot_config(robot_config)
    settings = PlantSettings(time_step_s=time_step)
    if solver_iterations is not None:
        settings = replace(settings, solver_iterations=solver_iterations)
    steps = max(1, round(duration_s / time_step))
    with MecanumPlant(cfg, settings) as plant:
        plant.set_wheel_rates(BaseKinematics.from_geometry(cfg.base).inverse(BENCH_TWIST))
        start, cpu_start = time.perf_counter(), time.process_time()
        plant.step(steps)
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
        distance = float(np.linalg.norm(plant.state().position_m[:2]))
    return {
        "benchmark": "plant",
        "time_step_s": time_step,
        "sim_duration_s": steps * time_step,
        "wall_s": wall,
        "steps": steps,
        "steps_per_s": steps / wall,
        "real_time_factor": steps * time_step / wall,
        "cpu_s": cpu,
        "real_time_factor_cpu": steps * time_step / cpu,
        "rollers_per_wheel": cfg.base.rollers_per_wheel,
        "solver_iterations": settings.solver_iterations,
        "distance_driven_m": distance,
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Run :func:`bench_plant` and print its JSON."""
    parser = argparse.ArgumentParser(description="Benchmark the PyBullet plant alone.")
    parser.add_argument("--duration", type=float, default=10.0, help="sim seconds to run")
    parser.add_argument("--time-step", type=float, default=DEFAULT_TIME_STEP_S,
                        help="physics step (s)")
    parser.add_argument("--solver-iterations", type=int, default=None,
                        help="constraint-solver iterations (default: the plant's)")
    args = parser.parse_args(argv)
    result = bench_plant(args.duration, args.time_step, solver_iterations=args.solver_iterations)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
