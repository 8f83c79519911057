"""Odometry calibration: the plant's realised body motion against the geometric model.

Real mecanum rollers do not quite deliver the ideal kinematics: a roller a little off the
bottom has its axis tilted out of the floor, which lowers the lateral gain, and the
compliant tread shortens the rolling radius (docs/plant.md). ``calibrate_body_gains``
drives the plant (no ROS) with the *geometric* inverse kinematics along +x, +y and yaw,
each with a trapezoid speed profile, and returns the ratio of the true displacement to
the one the wheel angles report through the geometric forward model. Those three ratios
are robot.yaml's ``base.body_axis_gains``, used by the controllers and the observer.

``python -m omni_humanoid_sim.calibrate`` prints them as YAML.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from omni_humanoid_control.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_control.robot_config import RobotConfig, load_robot_config
from omni_humanoid_sim.physics import MecanumPlant, PlantSettings

#: Calibration moves: (body twist at cruise, acceleration) per axis, at the default
#: velocity limits of the controllers (0.4 m/s per axis) and 1 rad/s.
MOVES: dict[str, tuple[tuple[float, float, float], float]] = {
    "x": ((0.4, 0.0, 0.0), 0.8),
    "y": ((0.0, 0.4, 0.0), 0.8),
    "yaw": ((0.0, 0.0, 1.0), 2.0),
}
CRUISE_S = 2.0
COMMAND_PERIOD_STEPS = 2


def _move_ratio(cfg: RobotConfig, axis: int, twist: np.ndarray, accel: float) -> float:
    geometric = dataclasses.replace(cfg.base, body_axis_gains=(1.0, 1.0, 1.0))
    kin = BaseKinematics.from_geometry(geometric, KinematicsMode.PHYSICAL)
    peak = float(np.max(np.abs(twist)))
    ramp = peak / accel
    with MecanumPlant(cfg, PlantSettings()) as plant:
        plant.step(250)  # settle on the tread
        start = plant.state()
        dt = plant.time_step_s * COMMAND_PERIOD_STEPS
        total = 2.0 * ramp + CRUISE_S
        t = 0.0
        while t < total:
            fraction = min(1.0, t / ramp, max(0.0, (total - t) / ramp))
            plant.set_wheel_rates(kin.inverse(twist * fraction))
            plant.step(COMMAND_PERIOD_STEPS)
            t += dt
        plant.set_wheel_rates(np.zeros(4))
        plant.step(250)
        end = plant.state()
    wheels = slice(0, 4)
    odometry = kin.forward(end.joint_positions_rad[wheels] - start.joint_positions_rad[wheels])
    if axis == 2:
        true = math.remainder(end.yaw_rad - start.yaw_rad, 2.0 * math.pi)
    else:
        true = float((end.position_m - start.position_m)[axis])
    return true / float(odometry[axis])


def calibrate_body_gains(cfg: RobotConfig | None = None) -> tuple[float, float, float]:
    """Measure (x, y, yaw) body-axis gains of the plant; about 15 s of simulated motion."""
    config = cfg or load_robot_config()
    gains = [
        _move_ratio(config, axis, np.array(MOVES[name][0]), MOVES[name][1])
        for axis, name in enumerate(("x", "y", "yaw"))
    ]
    return (gains[0], gains[1], gains[2])


def main(argv: Sequence[str] | None = None) -> int:
    """Print the measured gains as a robot.yaml line."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    gains = calibrate_body_gains()
    print("  body_axis_gains: [" + ", ".join(f"{g:.4f}" for g in gains) + "]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
