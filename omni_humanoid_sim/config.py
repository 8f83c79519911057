"""The sim nodes' parameters (config/plant.yaml, sensors.yaml) and the physics settings.

:class:`PlantSettings` are the physics settings that are not robot dimensions (the plant
takes them from :class:`PlantNodeConfig`, whose defaults they are); :class:`EncodersConfig`
and :class:`ImuConfig` are the sensor nodes' parameters. Neither rclpy nor PyBullet is
imported here: the harness reads the defaults without them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from omni_humanoid_core.param_schema import LockstepParam, ParameterError, RobotConfigParam, param
from omni_humanoid_core.recording_progress import LOCKSTEP_HISTORY_DEPTH, max_window_s
from omni_humanoid_core.robot_config import STANDARD_GRAVITY_M_S2
from omni_humanoid_core.run_end import RunEndParam
from omni_humanoid_sim.sensor_models import EncoderNoise, ImuNoise

#: Default physics step (s): 500 Hz. docs/plant.md: accurate to about 3 % against the
#: kinematics, and about twice as fast as 1 kHz, which missed the real-time target.
DEFAULT_TIME_STEP_S = 1.0 / 500.0


@dataclass(frozen=True)
class PlantSettings:
    """Simulation settings that are not robot dimensions.

    Attributes:
        time_step_s: fixed physics step (s).
        solver_iterations: constraint-solver iterations per step.
        ground_friction: Coulomb coefficient of the floor (PyBullet multiplies it with the
            roller tread's ``roller_friction``).
        gravity_m_s2: magnitude of gravity along -z (m/s^2).
        initial_pose: (x m, y m, yaw rad) of ``base_link`` in ``odom`` at t = 0.
    """

    time_step_s: float = DEFAULT_TIME_STEP_S
    solver_iterations: int = 30
    ground_friction: float = 1.0
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        """Raises ValueError for a non-positive step, friction or iteration count."""
        if not (math.isfinite(self.time_step_s) and 0.0 < self.time_step_s <= 0.05):
            raise ValueError(f"time_step_s must be in (0, 0.05], got {self.time_step_s}")
        if self.solver_iterations < 1:
            raise ValueError(f"solver_iterations must be >= 1, got {self.solver_iterations}")
        if not (math.isfinite(self.ground_friction) and self.ground_friction > 0.0):
            raise ValueError(f"ground_friction must be positive, got {self.ground_friction}")
        if not (math.isfinite(self.gravity_m_s2) and self.gravity_m_s2 >= 0.0):
            raise ValueError(f"gravity_m_s2 must be >= 0, got {self.gravity_m_s2}")
        if len(self.initial_pose) != 3 or not all(map(math.isfinite, self.initial_pose)):
            raise ValueError(f"initial_pose must be 3 finite numbers, got {self.initial_pose}")


_DEFAULTS = PlantSettings()


@dataclass(frozen=True, kw_only=True)
class PlantNodeConfig(LockstepParam, RunEndParam, RobotConfigParam):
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
    display_rate_hz: float = param(
        10.0, "/joint_states rate in sim time (Hz): every joint of the URDF, the 40 rollers "
        "included, for a display.", 1.0, 10000.0)
    ground_truth_rate_hz: float = param(
        250.0, "/sim/ground_truth rate in sim time (Hz).", 1.0, 10000.0)
    command_timeout: float = param(
        0.2, "Sim time (s) without a valid /wheel_cmd before the wheels stop; also the "
        "accepted stamp window around sim time.", 0.01, 10.0)
    publisher_handover_commands: int = param(
        25, "/wheel_cmd follows the publisher that sent the first command (by its sequence "
        "numbers) and rejects the commands of any other (foreign_publisher); after this "
        "many in a row of one other publisher, none of the followed one between them, that "
        "one is followed (a restarted controller).", 1, 100000)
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
        5.0, "Lockstep: wall time to wait for a tick's /wheel_cmd (or for the recorder) "
        "before the plant reports it and ends the run (exit code 1).", 0.1, 3600.0)
    lockstep_wait_for_recorder: bool = param(
        False, "Lockstep: do not step past the recorder's /recorder/progress plus "
        "lockstep_recorder_window_s, so its queues hold every message (the harness sets it "
        "when it runs the recorder; docs/lockstep.md#nothing-lost).", in_file=False)
    lockstep_recorder_window_s: float = param(
        0.2, "Lockstep with lockstep_wait_for_recorder: how far (s of sim time) the plant may "
        "step past the recorder's progress; at most (history depth 100 - 1) / the fastest "
        "stream's rate (0.396 s at 250 Hz).", 0.01, 0.396)

    def __post_init__(self) -> None:
        pose = self.initial_pose
        if len(pose) != 3 or not all(map(math.isfinite, pose)):
            raise ParameterError(f"initial_pose must be [x, y, yaw], finite, got {list(pose)}")
        _ = self.settings  # validates the physics settings at start-up
        if self.lockstep_wait_for_recorder:
            rate = min(1.0 / self.time_step, max(
                self.clock_rate_hz, self.joint_state_rate_hz, self.display_rate_hz,
                self.ground_truth_rate_hz, self.lockstep_command_rate_hz))
            if self.lockstep_recorder_window_s > max_window_s(rate):
                raise ParameterError(
                    f"lockstep_recorder_window_s {self.lockstep_recorder_window_s} s would let "
                    f"a {rate:g} Hz stream send more than the history depth "
                    f"{LOCKSTEP_HISTORY_DEPTH} before the recorder takes it; at most "
                    f"{max_window_s(rate):.3f} s")

    @property
    def settings(self) -> PlantSettings:
        """The physics settings."""
        x, y, yaw = (float(v) for v in self.initial_pose)
        return PlantSettings(time_step_s=self.time_step, solver_iterations=self.solver_iterations,
                             ground_friction=self.ground_friction, gravity_m_s2=self.gravity,
                             initial_pose=(x, y, yaw))


@dataclass(frozen=True, kw_only=True)
class EncodersConfig(LockstepParam, RobotConfigParam):
    """The encoders node's parameters (config/sensors.yaml)."""

    pulses_per_rev: int = param(2048, "Encoder pulses per wheel revolution, R (eq 18).",
                                1, 10_000_000)
    rate_hz: float = param(
        250.0, "/encoders rate in sim time (Hz); at most the joint-state rate.", 1.0, 10000.0)
    missed_pulse_probability: float = param(
        0.001, "Probability that a pulse is not counted.", 0.0, 0.5)
    dropout_probability: float = param(
        0.002, "Probability that a sample is not published.", 0.0, 0.5)
    seed: int = param(0, "Seed of the noise generator.", 0, 2**31 - 1)
    noise_free: bool = param(
        False, "True: no missed pulses and no dropouts (quantisation only).")

    def __post_init__(self) -> None:
        _ = self.noise  # validates the noise at start-up

    @property
    def noise(self) -> EncoderNoise:
        """The noise model (none if ``noise_free``)."""
        if self.noise_free:
            return EncoderNoise()
        return EncoderNoise(missed_pulse_probability=self.missed_pulse_probability,
                            dropout_probability=self.dropout_probability)


@dataclass(frozen=True, kw_only=True)
class ImuConfig(LockstepParam):
    """The imu node's parameters (config/sensors.yaml)."""

    rate_hz: float = param(
        250.0, "/imu rate in sim time (Hz); at most the ground-truth rate.", 1.0, 10000.0)
    gyro_bias_rad_s: float = param(0.005, "Constant bias of the yaw-rate gyro (rad/s).",
                                   -1.0, 1.0)
    gyro_noise_std_rad_s: float = param(0.01, "Gyro white noise std, each axis (rad/s).",
                                        0.0, 10.0)
    accel_noise_std_m_s2: float = param(
        0.05, "Accelerometer white noise std, each axis (m/s^2).", 0.0, 100.0)
    yaw_noise_std_rad: float = param(0.01, "Absolute-yaw white noise std (rad).", 0.0, 3.14)
    gravity: float = param(STANDARD_GRAVITY_M_S2, "Gravity magnitude (m/s^2).", 0.0, 100.0)
    seed: int = param(0, "Seed of the noise generator.", 0, 2**31 - 1)
    noise_free: bool = param(False, "True: no bias and no noise on any output.")

    def __post_init__(self) -> None:
        _ = self.noise  # validates the noise at start-up

    @property
    def noise(self) -> ImuNoise:
        """The noise model (none if ``noise_free``)."""
        if self.noise_free:
            return ImuNoise()
        return ImuNoise(gyro_bias_rad_s=self.gyro_bias_rad_s,
                        gyro_noise_std_rad_s=self.gyro_noise_std_rad_s,
                        accel_noise_std_m_s2=self.accel_noise_std_m_s2,
                        yaw_noise_std_rad=self.yaw_noise_std_rad)
