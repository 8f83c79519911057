"""fusion_observer's parameters (config/observer.yaml) and the fusion variances they give."""

from __future__ import annotations

from dataclasses import dataclass

from omni_humanoid_core.kinematics import (
    KinematicsMode,
)
from omni_humanoid_core.yaw_fusion import FusionMode, SensorVariances
from omni_humanoid_ros.params import LockstepParam, RobotConfigParam, param


@dataclass(frozen=True, kw_only=True)
class FusionObserverConfig(LockstepParam, RobotConfigParam):
    """fusion_observer's parameters (config/observer.yaml)."""

    kinematics_mode: str = param(
        "physical", "Base model: 'physical' (with robot.yaml's calibrated axis gains and "
        "odometry direction table) or 'paper' (eqs 9-10 as printed, uncalibrated).")
    fusion_mode: str = param(
        "filter", "'filter' (default): eq 26 made recursive, a Kalman filter of yaw and gyro "
        "bias on the gyro and the absolute yaw; 'variance': inverse-variance weights; "
        "'paper': equal weights (eqs 26-27 as printed).")
    initial_pose: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), "Start pose in odom: [x m, y m, yaw rad].")
    yaw_encoder_std_rad: float = param(
        0.05, "Encoder yaw std (rad): it drifts with roller slip, so over a run it is "
        "worth less than the compass.", 1e-6, 10.0)
    yaw_absolute_std_rad: float = param(0.01, "Absolute-yaw (compass) std (rad).", 1e-6, 10.0)
    yaw_gyro_std_rad: float = param(
        0.05, "Integrated-gyro yaw std (rad): it drifts with the bias left after the "
        "zero-velocity update.", 1e-6, 10.0)
    rate_encoder_std: float = param(0.02, "Encoder yaw-rate std (rad/s).", 1e-6, 10.0)
    rate_absolute_std: float = param(
        0.5, "Std of the absolute yaw's derivative (rad/s).", 1e-6, 100.0)
    rate_gyro_std: float = param(0.01, "Gyro rate std (rad/s).", 1e-6, 10.0)
    position_std_m: float = param(
        0.01, "Reported x/y std (m); position variance is not modelled.", 1e-6, 10.0)
    velocity_std_m_s: float = param(0.01, "Reported vx/vy std (m/s).", 1e-6, 10.0)
    stale_timeout_s: float = param(
        0.05, "A sensor silent this long (sim time) is stale; without fresh encoders no "
        "odometry is published, so the loops stop the robot (12 samples at 250 Hz: a single "
        "dropout is not a fault).", 0.01, 5.0)
    gyro_bias_time_constant_s: float = param(
        1.0, "Zero-velocity update of the gyro bias while the encoders show the base at "
        "rest (time constant, s), in fusion modes variance and paper (filter estimates "
        "the bias itself); 0 integrates the raw gyro as the paper does.", 0.0, 100.0)
    yaw_process_std_rad_sqrt_s: float = param(
        0.005, "fusion_mode 'filter': the yaw's process noise (gyro noise, rad/sqrt(s)); "
        "smaller trusts the gyro longer.", 1e-5, 1.0)
    bias_process_std_rad_s_sqrt_s: float = param(
        0.001, "fusion_mode 'filter': random walk of the gyro bias (rad/s/sqrt(s)).",
        1e-6, 1.0)
    input_grace_s: float = param(
        0.005, "Free-running: the longest wall time a sample waits for the other sensor "
        "(lockstep waits without a limit).", 0.0, 1.0)
    encoder_rate_margin: float = param(
        1.5, "An encoder sample implying a wheel speed above this times the motor limit "
        "(robot.yaml max_wheel_speed_rad_s) is rejected; samples continuing from such a jump "
        "are a counter reset and re-baseline the odometry.", 1.0, 100.0)
    encoder_rate_stride: int = param(
        3, "Samples between the three points of eq 19 for the published velocity "
        "(1 = consecutive; 3 = 12 ms at 250 Hz, three times less quantisation noise).",
        1, 50)
    odometry_lag_compensation: bool = param(
        True, "Report the odometry's position less robot.yaml's odometry_lag_s times the "
        "velocity: the body trails its wheels by about 9 ms of motion (the tread's shear; "
        "docs/plant.md \"Traction lag\"). Physical kinematics only.")
    odometry_roller_phase: bool = param(
        True, "Take the odometry's translation from the roller each wheel stands on "
        "(roller_phase.RollerPhaseForward) and correct it by robot.yaml's "
        "odometry_roller_phase_direction_table_deg: on a diagonal the two slow wheels' "
        "rollers make the lateral error swing by 8-9 mm, which this follows (docs/"
        "equations.md, \"the long tracks\"). false: the constant map and "
        "odometry_direction_table_deg. Physical kinematics only.")
    encoder_missed_pulse_probability: float = param(
        0.001, "The encoders' missed_pulse_probability (config/sensors.yaml: 0.001), "
        "compensated: the wheel angles are divided by 1 - p, the share of the motion the "
        "encoders count on average. Set it with the encoders' (0: none; omni-humanoid run "
        "sets 0 when the scenario's sensor_noise is none).",
        0.0, 0.5)

    def __post_init__(self) -> None:
        KinematicsMode(self.kinematics_mode)
        FusionMode(self.fusion_mode)
        if len(self.initial_pose) != 3:
            raise ValueError(f"initial_pose must be [x, y, yaw], got {list(self.initial_pose)}")

    @property
    def variances(self) -> SensorVariances:
        """The fusion's source variances, from the stds."""
        return SensorVariances(
            yaw_encoder_rad2=self.yaw_encoder_std_rad ** 2,
            yaw_absolute_rad2=self.yaw_absolute_std_rad ** 2,
            yaw_gyro_rad2=self.yaw_gyro_std_rad ** 2,
            rate_encoder=self.rate_encoder_std ** 2,
            rate_absolute=self.rate_absolute_std ** 2,
            rate_gyro=self.rate_gyro_std ** 2,
        )
