"""The plant node's parameters (config/plant.yaml); the physics defaults are PlantSettings'."""

from __future__ import annotations

import math
from dataclasses import dataclass

from omni_humanoid_ros.params import LockstepParam, ParameterError, RobotConfigParam, param
from omni_humanoid_sim.physics import PlantSettings

_DEFAULTS = PlantSettings()


@dataclass(frozen=True, kw_only=True)
class PlantNodeConfig(LockstepParam, RobotConfigParam):
    """The plant node's parameters (config/plant.yaml); physics defaults are PlantSettings'."""

    time_step: float = param(
        _DEFAULTS.time_step_s,
        "Fixed physics step (s); 1/500 keeps 4x real time (docs/plant.md).", 1e-4, 0.01)
    solver_iterations: int = param(
        _DEFAULTS.solver_iterations, "Constraint-solver iterations per step (docs/plant.md).",
        1, 200)
    rtf: float = param(1.0, "Real-time factor to pace sim time at; 0 = as fast as possible.",
                       0.0, 100.0)
    clock_rate_hz: float = param(
        50.0, "/clock rate in sim time (Hz): the slower loops and the PID wake on it.",
        1.0, 10000.0)
    joint_state_rate_hz: float = param(
        250.0, "/sim/joint_states rate in sim time (Hz).", 1.0, 10000.0)
    ground_truth_rate_hz: float = param(
        250.0, "/sim/ground_truth rate in sim time (Hz).", 1.0, 10000.0)
    command_timeout: float = param(
        0.2, "Sim time (s) without a valid /wheel_cmd before the wheels stop; also the "
        "accepted stamp window around sim time.", 0.01, 10.0)
    initial_pose: tuple[float, ...] = param(
        _DEFAULTS.initial_pose, "Start pose in odom: [x m, y m, yaw rad].")
    ground_friction: float = param(_DEFAULTS.ground_friction, "Floor friction coefficient.",
                                   0.01, 10.0)
    gravity: float = param(_DEFAULTS.gravity_m_s2, "Gravity magnitude (m/s^2).", 0.0, 100.0)
    diagnostics_period: float = param(1.0, "Wall time between /diagnostics (s).", 0.1, 60.0)
    lockstep_command_rate_hz: float = param(
        250.0, "Lockstep: the rate of the /wheel_cmd producer (the acceleration loop, or the "
        "PID's rate_hz); the plant waits for its command at each of its ticks.",
        1.0, 10000.0)
    lockstep_timeout_s: float = param(
        5.0, "Lockstep: wall time to wait for a tick's /wheel_cmd before the plant reports "
        "it and ends the run (exit code 1).", 0.1, 3600.0)

    def __post_init__(self) -> None:
        pose = self.initial_pose
        if len(pose) != 3 or not all(map(math.isfinite, pose)):
            raise ParameterError(f"initial_pose must be [x, y, yaw], finite, got {list(pose)}")
        _ = self.settings  # validates the physics settings at start-up

    @property
    def settings(self) -> PlantSettings:
        """The physics settings."""
        x, y, yaw = (float(v) for v in self.initial_pose)
        return PlantSettings(time_step_s=self.time_step, solver_iterations=self.solver_iterations,
                             ground_friction=self.ground_friction, gravity_m_s2=self.gravity,
                             initial_pose=(x, y, yaw))
