"""Odometry calibration: the plant's realised body motion against the kinematic model.

Real mecanum rollers do not quite deliver the ideal kinematics: a roller a little off the
bottom has its axis tilted out of the floor, which lowers the lateral gain, and the
compliant tread shortens the rolling radius (docs/plant.md). Two measurements, both on
the plant alone (no ROS), each move a trapezoid speed profile from rest to rest:

1. ``calibrate_body_gains`` drives the *geometric* inverse kinematics along +x, +y and
   yaw and returns the ratio of the true displacement to the one the wheel angles report
   through the geometric forward model: robot.yaml's ``base.body_axis_gains``, used by
   the controllers and the observer.
2. ``calibrate_direction_table`` drives the gain-corrected model in ``directions_deg``
   with the heading held (a proportional yaw loop on the true yaw, as the cascade holds
   it) and returns, per direction, the true over the odometric translation as a scale
   and a rotation: robot.yaml's ``base.odometry_direction_table_deg``, used by the
   observer (``encoder_odometry.OdometryCorrection``).

``python -m omni_humanoid_sim.calibrate`` measures both (the table relative to the new
gains) and prints them as robot.yaml lines; the moves run in parallel processes.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from functools import partial

import numpy as np

from omni_humanoid_control.core.kinematics import BaseKinematics, KinematicsMode, rotation
from omni_humanoid_control.core.robot_config import RobotConfig, load_robot_config
from omni_humanoid_sim.physics import MecanumPlant, PlantSettings

#: Axis-gain moves: (body twist at cruise, acceleration) per axis, at the default
#: velocity limits of the controllers (0.4 m/s per axis) and 1 rad/s.
MOVES: dict[str, tuple[tuple[float, float, float], float]] = {
    "x": ((0.4, 0.0, 0.0), 0.8),
    "y": ((0.0, 0.4, 0.0), 0.8),
    "yaw": ((0.0, 0.0, 1.0), 2.0),
}
CRUISE_S = 2.0
COMMAND_PERIOD_STEPS = 2
#: Direction-table moves: cruise speed (the per-axis velocity limit), acceleration.
TABLE_SPEED_M_S = 0.4
TABLE_ACCEL_M_S2 = 0.8
TABLE_DIRECTIONS_DEG = tuple(float(d) for d in range(0, 360, 15))
#: Heading hold of the table moves (rad/s per rad of yaw error).
YAW_HOLD_GAIN = 5.0


@dataclasses.dataclass(frozen=True)
class Move:
    """What one move did: odometric and true displacement in the start frame."""

    odometry_xy_m: np.ndarray  # the wheel odometry, rotated to odom by the true yaw
    odometry_yaw_rad: float
    true_xy_m: np.ndarray
    true_yaw_rad: float


def drive(cfg: RobotConfig, kin: BaseKinematics, twist: np.ndarray, accel: float,
          *, hold_yaw: bool) -> Move:
    """Drive ``twist`` (body frame) with a trapezoid profile from rest, then stop.

    ``accel`` is in the unit of the twist's largest component per second. The plant
    starts at the origin with yaw 0, so the start frame is ``odom``.
    """
    peak = float(np.max(np.abs(twist)))
    ramp = peak / accel
    odometry = np.zeros(3)
    with MecanumPlant(cfg, PlantSettings()) as plant:
        plant.step(250)  # settle on the tread
        start = plant.state()
        wheels = start.joint_positions_rad[:4].copy()

        def advance() -> None:
            nonlocal wheels
            plant.step(COMMAND_PERIOD_STEPS)
            state = plant.state()
            body = kin.forward(state.joint_positions_rad[:4] - wheels)
            wheels = state.joint_positions_rad[:4].copy()
            odometry[:2] += rotation(state.yaw_rad) @ body[:2]
            odometry[2] += body[2]

        dt = plant.time_step_s * COMMAND_PERIOD_STEPS
        total = 2.0 * ramp + CRUISE_S
        t = 0.0
        while t < total:
            fraction = min(1.0, t / ramp, max(0.0, (total - t) / ramp))
            command = twist * fraction
            if hold_yaw:
                command[2] = -YAW_HOLD_GAIN * math.remainder(
                    plant.state().yaw_rad - start.yaw_rad, 2.0 * math.pi)
            plant.set_wheel_rates(kin.inverse(command))
            advance()
            t += dt
        plant.set_wheel_rates(np.zeros(4))
        for _ in range(250 // COMMAND_PERIOD_STEPS):
            advance()
        end = plant.state()
    return Move(odometry_xy_m=odometry[:2].copy(), odometry_yaw_rad=float(odometry[2]),
                true_xy_m=(end.position_m - start.position_m)[:2],
                true_yaw_rad=math.remainder(end.yaw_rad - start.yaw_rad, 2.0 * math.pi))


def _axis_gain(cfg: RobotConfig, axis: str) -> float:
    geometric = dataclasses.replace(cfg.base, body_axis_gains=(1.0, 1.0, 1.0))
    kin = BaseKinematics.from_geometry(geometric, KinematicsMode.PHYSICAL)
    twist, accel = MOVES[axis]
    move = drive(cfg, kin, np.array(twist), accel, hold_yaw=False)
    if axis == "yaw":
        return move.true_yaw_rad / move.odometry_yaw_rad
    index = 0 if axis == "x" else 1
    return float(move.true_xy_m[index] / move.odometry_xy_m[index])


def _direction_row(cfg: RobotConfig, direction_deg: float) -> tuple[float, float, float]:
    kin = BaseKinematics.from_geometry(cfg.base, KinematicsMode.PHYSICAL)
    heading = math.radians(direction_deg)
    twist = np.array([math.cos(heading), math.sin(heading), 0.0]) * TABLE_SPEED_M_S
    move = drive(cfg, kin, twist, TABLE_ACCEL_M_S2, hold_yaw=True)
    gain = complex(*move.true_xy_m) / complex(*move.odometry_xy_m)
    return (direction_deg, abs(gain), math.degrees(math.atan2(gain.imag, gain.real)))


def _workers(jobs: int) -> int:
    return max(1, min(jobs, os.cpu_count() or 1))


def calibrate_body_gains(cfg: RobotConfig | None = None) -> tuple[float, float, float]:
    """Measure (x, y, yaw) body-axis gains of the plant; about 15 s of simulated motion."""
    config = cfg or load_robot_config()
    with ProcessPoolExecutor(_workers(len(MOVES))) as pool:
        gains = list(pool.map(partial(_axis_gain, config), ("x", "y", "yaw")))
    return (gains[0], gains[1], gains[2])


def calibrate_direction_table(
    cfg: RobotConfig | None = None, directions_deg: Sequence[float] = TABLE_DIRECTIONS_DEG
) -> list[tuple[float, float, float]]:
    """Measure (direction deg, scale, rotation deg) rows against ``cfg``'s axis gains.

    About 3.5 s of simulated motion per direction.
    """
    config = cfg or load_robot_config()
    with ProcessPoolExecutor(_workers(len(directions_deg))) as pool:
        return list(pool.map(partial(_direction_row, config), directions_deg))


def main(argv: Sequence[str] | None = None) -> int:
    """Print the measured gains and direction table as robot.yaml lines."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    cfg = load_robot_config()
    gains = calibrate_body_gains(cfg)
    print("  body_axis_gains: [" + ", ".join(f"{g:.4f}" for g in gains) + "]")
    calibrated = dataclasses.replace(cfg, base=dataclasses.replace(cfg.base,
                                                                   body_axis_gains=gains))
    print("  odometry_direction_table_deg:")
    for direction, scale, rotation_deg in calibrate_direction_table(calibrated):
        print(f"    - [{direction:5.1f}, {scale:.5f}, {rotation_deg:+.4f}]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
