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
   observer (``odometry_correction.OdometryCorrection``). The same moves read through
   ``roller_phase.RollerPhaseForward`` give ``odometry_roller_phase_direction_table_deg``,
   the table of the observer's ``odometry_roller_phase``.

3. ``calibrate_odometry_lag`` drives the fully corrected model in ``LAG_DIRECTIONS_DEG``
   and fits, over each whole move, the lead of the odometry over the true position as a
   time: the compliant tread lets the body trail its wheels by about 9 ms of motion
   (3.6 mm at 0.4 m/s), which the rest-to-rest gains and table cannot see: robot.yaml's
   ``base.odometry_lag_s``, used by the observer.

All run their moves on a :class:`Drive` (the plant and its wheel odometry), which the
moves of ``omni-humanoid bench odometry`` (``omni_humanoid_sim.odometry_moves``) share to
check the shipped gains and table out of sample.

``python -m omni_humanoid_sim.calibrate`` measures all three (the table relative to the
new gains, the lag relative to both) and prints them as robot.yaml lines; the moves run
in parallel processes.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from functools import partial

import numpy as np

from omni_humanoid_core.kinematics import BaseKinematics, KinematicsMode, rotation
from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_core.robot_config import RobotConfig, load_robot_config
from omni_humanoid_core.roller_phase import RollerPhaseForward
from omni_humanoid_sim.config import PlantSettings
from omni_humanoid_sim.physics import MecanumPlant

#: Axis-gain moves: (body twist at cruise, acceleration) per axis, at the default
#: velocity limits of the controllers (0.4 m/s per axis) and 1 rad/s.
MOVES: dict[str, tuple[tuple[float, float, float], float]] = {
    "x": ((0.4, 0.0, 0.0), 0.8),
    "y": ((0.0, 0.4, 0.0), 0.8),
    "yaw": ((0.0, 0.0, 1.0), 2.0),
}
CRUISE_S = 2.0
COMMAND_PERIOD_STEPS = 2
#: Physics steps of rest: to settle before a drive and after each leg (0.5 s).
REST_STEPS = 250
#: Direction-table moves: cruise speed (the per-axis velocity limit), acceleration.
TABLE_SPEED_M_S = 0.4
TABLE_ACCEL_M_S2 = 0.8
TABLE_DIRECTIONS_DEG = tuple(float(d) for d in range(0, 360, 15))
#: Odometry-lag moves: the body directions (deg) of the table moves the lag is fitted on.
LAG_DIRECTIONS_DEG = tuple(float(d) for d in range(0, 360, 45))
#: Heading hold of the table moves (rad/s per rad of yaw error).
YAW_HOLD_GAIN = 5.0


@dataclasses.dataclass(frozen=True)
class Move:
    """What the plant did since a :class:`Drive` started, in the start frame.

    The start frame is the body frame after the plant settled: origin at the start
    position, x along the start heading.

    Attributes:
        odometry_xy_m: (2,) the wheel odometry through the drive's model, each increment
            rotated by the true yaw (m).
        odometry_yaw_rad: the odometry's yaw (rad, not wrapped).
        corrected_xy_m: (2,) the same odometry with the drive's direction table applied
            to each increment, as the observer applies it (m).
        true_xy_m: (2,) the true displacement (m).
        true_yaw_rad: the true yaw change (rad, wrapped to (-pi, pi]).
        roller_phase_xy_m: (2,) the odometry through the drive's
            :class:`RollerPhaseForward`, rotated the same way (m; None without one).
    """

    odometry_xy_m: np.ndarray
    odometry_yaw_rad: float
    corrected_xy_m: np.ndarray
    true_xy_m: np.ndarray
    true_yaw_rad: float
    roller_phase_xy_m: np.ndarray | None = None


class Drive:
    """The plant and its wheel odometry, driven leg by leg from rest to rest.

    The plant starts at the origin with yaw ``start_yaw_rad`` and settles on its tread
    for ``REST_STEPS``; that state is the start. Every command period the wheel angles'
    increment goes through ``kin``'s forward map; its translation, rotated by the true
    yaw, is added to the odometry both as it is and through ``correction``. Use as a
    context manager, or call :meth:`close`.

    Args:
        cfg: the robot (robot.yaml).
        kin: the model that turns body twists into wheel rates and wheel angles back into
            body motion.
        start_yaw_rad: the plant's initial heading in ``odom`` (rad).
        correction: the direction table of the corrected odometry (default: identity).
        on_sample: called after every command period with the :class:`Move` so far.
        roller_phase: also integrate the odometry through this map (``Move``'s
            ``roller_phase_xy_m``).
    """

    def __init__(self, cfg: RobotConfig, kin: BaseKinematics, *, start_yaw_rad: float = 0.0,
                 correction: OdometryCorrection | None = None,
                 on_sample: Callable[[Move], None] | None = None,
                 roller_phase: RollerPhaseForward | None = None) -> None:
        self._kin = kin
        self._correction = correction or OdometryCorrection.identity()
        self._on_sample = on_sample
        self._roller_phase = roller_phase
        self._plant = MecanumPlant(cfg, PlantSettings(initial_pose=(0.0, 0.0, start_yaw_rad)))
        try:
            self._plant.step(REST_STEPS)  # settle on the tread
            self._start = self._state = self._plant.state()
        except Exception:
            self.close()
            raise
        self._wheels = self._start.joint_positions_rad[:4].copy()
        self._odometry = np.zeros(3)
        self._corrected = np.zeros(2)
        self._phase = np.zeros(2)

    def __enter__(self) -> Drive:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the plant."""
        self._plant.close()

    def leg(self, twist: np.ndarray, accel: float, *, hold_yaw: bool,
            cruise_s: float = CRUISE_S) -> None:
        """Drive ``twist`` (body frame) with a trapezoid profile from rest, then rest.

        Args:
            twist: (3,) body twist at cruise (vx m/s, vy m/s, wz rad/s).
            accel: the ramps' acceleration in the unit of the twist's largest component
                per second; each ramp lasts ``max|twist| / accel``.
            hold_yaw: replace the yaw rate by a proportional loop on the true yaw that
                holds the start heading (as the cascade holds it).
            cruise_s: time at the full twist between the ramps (s).
        """
        ramp = float(np.max(np.abs(twist))) / accel
        dt = self._plant.time_step_s * COMMAND_PERIOD_STEPS
        total = 2.0 * ramp + cruise_s
        t = 0.0
        while t < total:
            fraction = min(1.0, t / ramp, max(0.0, (total - t) / ramp))
            command = twist * fraction
            if hold_yaw:
                command[2] = -YAW_HOLD_GAIN * math.remainder(
                    self._state.yaw_rad - self._start.yaw_rad, 2.0 * math.pi)
            self._plant.set_wheel_rates(self._kin.inverse(command))
            self._advance()
            t += dt
        self._plant.set_wheel_rates(np.zeros(4))
        for _ in range(REST_STEPS // COMMAND_PERIOD_STEPS):
            self._advance()

    @property
    def command_period_s(self) -> float:
        """The time between two samples of ``on_sample`` (s)."""
        return self._plant.time_step_s * COMMAND_PERIOD_STEPS

    def displacement(self) -> Move:
        """What the plant did since the start, in the start frame."""
        back = rotation(-self._start.yaw_rad)
        return Move(odometry_xy_m=self._odometry[:2].copy(),
                    odometry_yaw_rad=float(self._odometry[2]),
                    corrected_xy_m=self._corrected.copy(),
                    true_xy_m=back @ (self._state.position_m - self._start.position_m)[:2],
                    true_yaw_rad=math.remainder(self._state.yaw_rad - self._start.yaw_rad,
                                                2.0 * math.pi),
                    roller_phase_xy_m=None if self._roller_phase is None else self._phase.copy())

    def _advance(self) -> None:
        self._plant.step(COMMAND_PERIOD_STEPS)
        self._state = self._plant.state()
        wheels = self._state.joint_positions_rad[:4]
        body = self._kin.forward(wheels - self._wheels)
        turn = rotation(self._state.yaw_rad - self._start.yaw_rad)
        if self._roller_phase is not None:
            phased = self._roller_phase.forward(0.5 * (wheels + self._wheels),
                                                wheels - self._wheels)
            self._phase += turn @ phased[:2]
        self._wheels = wheels.copy()
        self._odometry[:2] += turn @ body[:2]
        self._odometry[2] += body[2]
        self._corrected += turn @ self._correction.apply(body[:2])
        if self._on_sample is not None:
            self._on_sample(self.displacement())


def drive(cfg: RobotConfig, kin: BaseKinematics, twist: np.ndarray, accel: float,
          *, hold_yaw: bool, roller_phase: RollerPhaseForward | None = None) -> Move:
    """One :meth:`Drive.leg` of ``twist`` from the origin at yaw 0, without a table (and
    through ``roller_phase`` too, if given)."""
    with Drive(cfg, kin, roller_phase=roller_phase) as plant:
        plant.leg(twist, accel, hold_yaw=hold_yaw)
        return plant.displacement()


def _axis_gain(cfg: RobotConfig, axis: str) -> float:
    geometric = dataclasses.replace(cfg.base, body_axis_gains=(1.0, 1.0, 1.0))
    kin = BaseKinematics.from_geometry(geometric, KinematicsMode.PHYSICAL)
    twist, accel = MOVES[axis]
    move = drive(cfg, kin, np.array(twist), accel, hold_yaw=False)
    if axis == "yaw":
        return move.true_yaw_rad / move.odometry_yaw_rad
    index = 0 if axis == "x" else 1
    return float(move.true_xy_m[index] / move.odometry_xy_m[index])


def _direction_row(cfg: RobotConfig, direction_deg: float, *, roller_phase: bool = False
                   ) -> tuple[float, float, float]:
    kin = BaseKinematics.from_geometry(cfg.base, KinematicsMode.PHYSICAL)
    heading = math.radians(direction_deg)
    twist = np.array([math.cos(heading), math.sin(heading), 0.0]) * TABLE_SPEED_M_S
    move = drive(cfg, kin, twist, TABLE_ACCEL_M_S2, hold_yaw=True,
                 roller_phase=RollerPhaseForward(cfg.base) if roller_phase else None)
    odometry = move.odometry_xy_m if move.roller_phase_xy_m is None else move.roller_phase_xy_m
    gain = complex(*move.true_xy_m) / complex(*odometry)
    return (direction_deg, abs(gain), math.degrees(math.atan2(gain.imag, gain.real)))


def _lag_terms(cfg: RobotConfig, direction_deg: float) -> tuple[float, float]:
    """(sum of lead . v, sum of v . v) over one move: the least-squares lag's two sums."""
    kin = BaseKinematics.from_geometry(cfg.base, KinematicsMode.PHYSICAL)
    heading = math.radians(direction_deg)
    twist = np.array([math.cos(heading), math.sin(heading), 0.0]) * TABLE_SPEED_M_S
    samples: list[Move] = []
    with Drive(cfg, kin, correction=OdometryCorrection.from_geometry(cfg.base),
               on_sample=samples.append) as plant:
        plant.leg(twist, TABLE_ACCEL_M_S2, hold_yaw=True)
        dt = plant.command_period_s
    true = np.array([m.true_xy_m for m in samples])
    lead = np.array([m.corrected_xy_m for m in samples]) - true
    velocity = np.gradient(true, dt, axis=0)
    return float(np.sum(lead * velocity)), float(np.sum(velocity * velocity))


def _workers(jobs: int) -> int:
    return max(1, min(jobs, os.cpu_count() or 1))


def calibrate_body_gains(cfg: RobotConfig | None = None) -> tuple[float, float, float]:
    """Measure (x, y, yaw) body-axis gains of the plant; about 15 s of simulated motion."""
    config = cfg or load_robot_config()
    with ProcessPoolExecutor(_workers(len(MOVES))) as pool:
        gains = list(pool.map(partial(_axis_gain, config), ("x", "y", "yaw")))
    return (gains[0], gains[1], gains[2])


def calibrate_direction_table(
    cfg: RobotConfig | None = None, directions_deg: Sequence[float] = TABLE_DIRECTIONS_DEG,
    *, roller_phase: bool = False
) -> list[tuple[float, float, float]]:
    """Measure (direction deg, scale, rotation deg) rows against ``cfg``'s axis gains:
    of the constant map's odometry, or with ``roller_phase`` of
    :class:`RollerPhaseForward`'s (robot.yaml's
    ``odometry_roller_phase_direction_table_deg``).

    About 3.5 s of simulated motion per direction.
    """
    config = cfg or load_robot_config()
    with ProcessPoolExecutor(_workers(len(directions_deg))) as pool:
        return list(pool.map(partial(_direction_row, config, roller_phase=roller_phase),
                             directions_deg))


def calibrate_odometry_lag(cfg: RobotConfig | None = None,
                           directions_deg: Sequence[float] = LAG_DIRECTIONS_DEG) -> float:
    """Measure the odometry's lead over the true position as a time (s), against ``cfg``'s
    gains and direction table: the least-squares ``tau`` of ``odometry - true = tau v``
    over every sample of the moves. About 3.5 s of simulated motion per direction."""
    config = cfg or load_robot_config()
    with ProcessPoolExecutor(_workers(len(directions_deg))) as pool:
        terms = list(pool.map(partial(_lag_terms, config), directions_deg))
    return sum(t[0] for t in terms) / sum(t[1] for t in terms)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the measured gains, direction table and lag as robot.yaml lines."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    cfg = load_robot_config()
    gains = calibrate_body_gains(cfg)
    print("  body_axis_gains: [" + ", ".join(f"{g:.4f}" for g in gains) + "]")
    calibrated = dataclasses.replace(cfg, base=dataclasses.replace(cfg.base,
                                                                   body_axis_gains=gains))
    table = calibrate_direction_table(calibrated)
    for key, rows in (("odometry_direction_table_deg", table),
                      ("odometry_roller_phase_direction_table_deg",
                       calibrate_direction_table(calibrated, roller_phase=True))):
        print(f"  {key}:")
        for direction, scale, rotation_deg in rows:
            print(f"    - [{direction:5.1f}, {scale:.5f}, {rotation_deg:+.4f}]")
    with_table = dataclasses.replace(calibrated, base=dataclasses.replace(
        calibrated.base, odometry_direction_table=tuple(
            (math.radians(d), scale, math.radians(r)) for d, scale, r in table)))
    print(f"  odometry_lag_s: {calibrate_odometry_lag(with_table):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
