# Over 400 lines: all eight control configs, a third of it the loops' shared LoopConfig.
"""Every control node's parameters (config/cascade.yaml, observer.yaml, arm.yaml).

One frozen config dataclass per node (``core.param_schema``): :class:`LoopConfig`, the
parameters the three loops and the PID baseline share (cascade.yaml's ``/**`` block), and
:class:`GoalConfig`, the goal rules of position_loop and pid_baseline, are combined into
each loop's own config. No rclpy here: the harness reads the defaults without loading it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from omni_humanoid_core.cascade import FeedbackForm
from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.goals import Workspace
from omni_humanoid_core.kinematics import KinematicsMode
from omni_humanoid_core.limits import AxisLimits, LimitMode
from omni_humanoid_core.param_schema import (
    LockstepParam,
    NodeConfig,
    ParameterError,
    RobotConfigParam,
    param,
)
from omni_humanoid_core.pid import PidGains
from omni_humanoid_core.yaw_fusion import FusionMode, SensorVariances

MIN_ACCELERATION_RATE_HZ = 200.0
#: The values of ``yaw_acceleration_feedback``.
YAW_ACCELERATION_FEEDBACK = ("command", "measured")


@dataclass(frozen=True, kw_only=True)
class LoopConfig(LockstepParam, RobotConfigParam):
    """The parameters every loop and the PID baseline share (config/cascade.yaml ``/**``)."""

    kinematics_mode: str = param(
        "physical", "Base model: 'physical' (derived from the roller geometry) or 'paper' "
        "(eqs 9-10 as printed).")
    position_rate_hz: float = param(10.0, "Position loop (Prop. 5) rate in sim time.",
                                    1.0, 100.0)
    velocity_rate_hz: float = param(50.0, "Velocity loop (Prop. 6) rate in sim time.",
                                    2.0, 500.0)
    acceleration_rate_hz: float = param(
        250.0, "Acceleration loop (Prop. 7) rate in sim time; at least 200 Hz.", 1.0, 1000.0)
    max_velocity: tuple[float, ...] = param(
        (0.4, 0.4, 1.0), "Per-axis velocity limits (x m/s, y m/s, yaw rad/s).")
    max_acceleration: tuple[float, ...] = param(
        (0.8, 0.8, 2.0), "Per-axis acceleration limits (x m/s^2, y m/s^2, yaw rad/s^2).")
    limit_mode: str = param(
        "scale", "How the limits apply: 'scale' shrinks the whole vector (its direction is "
        "kept), 'clip' saturates each axis, 'none' applies no limit (Table 1 as printed).")
    feedback_form: str = param(
        "horizon", "Feedbacks 1 (position_loop) and 2 (velocity_loop): 'horizon' is "
        "(prediction - observation) / horizon_s; 'printed' is Table 1's (3 x_t - 4 x_{t-1} "
        "+ x_{t-2}) / dt of the observations alone.")
    reference_trajectory: bool = param(
        False, "Drive along a time-optimal, jerk-limited reference per segment (Ruckig), its "
        "velocity and acceleration fed forward to the inner loops; false: the paper's goal "
        "error alone (Table 1 as printed).")
    max_jerk: tuple[float, ...] = param(
        (8.0, 8.0, 20.0), "Per-axis jerk limits of the reference (x m/s^3, y m/s^3, yaw "
        "rad/s^3).")
    reference_fraction: float = param(
        0.9, "Share of max_velocity and max_acceleration the reference plans with, so that "
        "the loops have headroom to close a tracking error.", 0.1, 1.0)
    reference_lead_s: float = param(
        0.03, "The reference's velocity and acceleration are fed forward this much ahead "
        "of its pose, against the lag of the inner loops and the plant (about 30 ms measured "
        "on four_points).", 0.0, 0.2)
    pass_waypoints: bool = param(
        False, "With reference_trajectory: pass every point of a /goal_path but the last "
        "without stopping, at waypoint_speed_fraction of the speed the limits allow along "
        "the bisector of the two segments, times cos(turn / 2); /goal_point goals stop.")
    waypoint_speed_fraction: float = param(
        0.5, "pass_waypoints: the share of the bisector's speed limit a waypoint is passed "
        "with.", 0.0, 1.0)
    replan_error_m: float = param(
        0.05, "A tracking error beyond this re-plans the reference from the estimate.",
        0.005, 1.0)
    stale_timeout_s: float = param(
        0.2, "An input older than this (sim time) is stale: outputs go to zero.", 0.01, 5.0)
    observer_rate_hz: float = param(
        250.0, "Rate of /observer/odom and /observer/accel in sim time: the sensors' rate "
        "(config/sensors.yaml).", 1.0, 10000.0)
    input_grace_s: float = param(
        0.005, "Free-running: the longest wall time a due tick waits for its inputs before "
        "it runs with the newest ones there are (lockstep waits without a limit).",
        0.0, 1.0)
    publisher_handover_messages: int = param(
        25, "Each input follows the publisher its stream started with (by its sequence "
        "numbers) and drops the messages of any other (foreign_publisher); after this many "
        "in a row of one other publisher, none of the followed one between them, that one "
        "is followed (a restarted node).", 1, 100000)

    def __post_init__(self) -> None:
        for name, enum in (("kinematics_mode", KinematicsMode), ("limit_mode", LimitMode),
                           ("feedback_form", FeedbackForm)):
            value = getattr(self, name)
            try:
                enum(value)
            except ValueError:
                choices = " or ".join(repr(member.value) for member in enum)
                raise ParameterError(f"{name} must be {choices}, got {value!r}") from None
        _ = self.limits, self.jerk  # validates the limits at start-up
        if self.pass_waypoints and not self.reference_trajectory:
            raise ParameterError("pass_waypoints needs reference_trajectory: true")

    @property
    def mode(self) -> KinematicsMode:
        """The base model."""
        return KinematicsMode(self.kinematics_mode)

    @property
    def form(self) -> FeedbackForm:
        """The derivative form of feedbacks 1 and 2."""
        return FeedbackForm(self.feedback_form)

    @property
    def limits(self) -> AxisLimits:
        """The per-axis limits; ParameterError if they are malformed."""
        try:
            return AxisLimits(
                max_velocity=_triple(self.max_velocity),
                max_acceleration=_triple(self.max_acceleration),
                mode=LimitMode(self.limit_mode))
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc

    @property
    def reference_limits(self) -> AxisLimits:
        """The limits the reference plans with: ``reference_fraction`` of the limits."""
        share = self.reference_fraction
        limits = self.limits
        return AxisLimits(
            max_velocity=_triple([share * v for v in limits.max_velocity]),
            max_acceleration=_triple([share * a for a in limits.max_acceleration]))

    @property
    def jerk(self) -> tuple[float, float, float]:
        """The per-axis jerk limits; ParameterError unless three positive finite values."""
        try:
            jerk = _triple(self.max_jerk)
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc
        if not all(math.isfinite(j) and j > 0.0 for j in jerk):
            raise ParameterError(f"max_jerk must be three positive finite limits, got {jerk}")
        return jerk

    @property
    def loop_rate_hz(self) -> float:
        """This node's own rate (each loop's config names its rate)."""
        raise NotImplementedError

    def check_rate_order(self) -> None:
        """Raise ParameterError unless position < velocity < acceleration >= 200 Hz."""
        p, v, a = self.position_rate_hz, self.velocity_rate_hz, self.acceleration_rate_hz
        if not p < v < a:
            raise ParameterError(
                f"loop rates must satisfy position < velocity < acceleration; got "
                f"position_rate_hz={p}, velocity_rate_hz={v}, acceleration_rate_hz={a}")
        if a < MIN_ACCELERATION_RATE_HZ:
            raise ParameterError(
                f"acceleration_rate_hz={a} is below the minimum {MIN_ACCELERATION_RATE_HZ} Hz")


@dataclass(frozen=True, kw_only=True)
class GoalConfig(NodeConfig):
    """The goal parameters of position_loop and pid_baseline."""

    goal_tolerance_m: float = param(
        0.01, "The goal tolerance (m): a goal is announced reached when the estimate is within "
        "reach_fraction of it (eq 46's floor), leaving the rest to the observer's error.",
        1e-4, 1.0)
    convergence_eps_rel: float = param(
        0.0, "Relative term of eq 46: reached when |e| < reach_fraction tol + eps_rel |goal| "
        "(0: off, the absolute floor alone).", 0.0, 0.1)
    convergence_floor: bool = param(
        True, "Eq 46 with its absolute floor, reach_fraction x goal_tolerance_m "
        "(docs/equations.md, Def. 4); false: eq 46 as printed, |e| / |goal| < "
        "convergence_eps_rel, which never holds for a goal at the origin.")
    reach_fraction: float = param(
        0.4, "Announce a goal reached when the estimate is within this fraction of "
        "goal_tolerance_m, leaving the rest of the tolerance to the observer's error.",
        0.05, 1.0)
    hold_initial_heading: bool = param(
        True, "Hold the first observed yaw as the heading reference (else heading_ref_rad; "
        "omni-humanoid run sets the scenario's initial yaw, which the first observed yaw "
        "misses by the compass noise of one sample).")
    heading_ref_rad: float = param(
        0.0, "Heading reference when not holding the initial one.", -math.pi, math.pi,
        in_file=False)
    workspace: tuple[float, ...] = param(
        (-10.0, 10.0, -10.0, 10.0),
        "Accepted goal bounds in odom: [x_min, x_max, y_min, y_max] (m).")
    heading_tolerance_rad: float = param(
        0.035, "A /goal_pose (a goal with a heading) is reached only once the estimated yaw "
        "is also within this of its heading (rad; 0.035 is 2 deg).", 0.001, 0.5)
    cmd_vel_timeout_s: float = param(
        0.5, "A /cmd_vel or /cmd_vel_stamped command holds this long (s of sim time); after "
        "it the velocity reference ramps to rest at max_acceleration.", 0.05, 5.0)
    cmd_vel_margin: float = param(
        0.1, "A velocity command component beyond its max_velocity by up to this share is "
        "clamped to the limit; beyond that the command is rejected.", 0.0, 1.0)

    def __post_init__(self) -> None:
        _ = self.goal_workspace  # validates the bounds at start-up
        if not self.convergence_floor and self.convergence_eps_rel == 0.0:
            raise ParameterError("convergence_floor false (eq 46 as printed) needs "
                                 "convergence_eps_rel > 0: no goal could be reached")

    @property
    def goal_workspace(self) -> Workspace:
        """The accepted goal bounds; ParameterError if malformed."""
        if len(self.workspace) != 4:
            raise ParameterError(
                f"workspace must be [x_min, x_max, y_min, y_max], got {list(self.workspace)}")
        try:
            return Workspace(*(float(v) for v in self.workspace))
        except ValueError as exc:
            raise ParameterError(f"workspace: {exc}") from exc

    @property
    def criterion(self) -> ConvergenceCriterion:
        """Eq (46) with the announced fraction of the tolerance as its floor (or none)."""
        floor = self.goal_tolerance_m * self.reach_fraction if self.convergence_floor else 0.0
        return ConvergenceCriterion(eps_rel=self.convergence_eps_rel, eps_abs=floor)


@dataclass(frozen=True, kw_only=True)
class PositionLoopConfig(GoalConfig, LoopConfig):
    """position_loop's parameters (its own, the goal ones and the shared loop ones)."""

    horizon_s: float = param(
        0.8, "tau_position: feedback 1 asks to close the pose error over this time.",
        0.05, 10.0)
    reference_horizon_s: float = param(
        0.15, "tau_position with a reference (reference_trajectory): the error to the "
        "reference's pose is closed over this time (the reference feeds its velocity "
        "forward, so the feedback only closes the tracking error).", 0.05, 10.0)
    decel_fraction: float = param(
        0.7, "Share of max_acceleration the approach profile brakes with (0: no approach "
        "profile, the paper's).", 0.0, 1.0)
    cross_track_horizon_s: float = param(
        0.3, "Close the error across the straight segment over this time (0: off, the "
        "paper's plain goal error).", 0.0, 10.0)

    def __post_init__(self) -> None:
        LoopConfig.__post_init__(self)
        GoalConfig.__post_init__(self)

    @property
    def loop_rate_hz(self) -> float:
        """The position loop's rate."""
        return self.position_rate_hz


@dataclass(frozen=True, kw_only=True)
class VelocityLoopConfig(LoopConfig):
    """velocity_loop's parameters (its own and the shared loop ones)."""

    horizon_s: float = param(
        0.15, "tau_velocity: feedback 2 asks to close the velocity error over this time.",
        0.005, 5.0)

    @property
    def loop_rate_hz(self) -> float:
        """The velocity loop's rate."""
        return self.velocity_rate_hz


@dataclass(frozen=True, kw_only=True)
class AccelerationLoopConfig(LoopConfig):
    """acceleration_loop's parameters (its own and the shared loop ones)."""

    accel_gain: float = param(
        0.1, "Relaxation of step 3's successive approximation (eq 44); 1 is literal. "
        "Low, because the accelerometer feedback carries the rollers' vibration; the "
        "acceleration follows its reference with a time constant of about 4 ms / gain.",
        0.001, 1.0)
    yaw_acceleration_feedback: str = param(
        "command", "u''_hat of step 3 (eq 44) for yaw, which the IMU does not measure "
        "(/observer/accel's yaw is 0): 'command' takes the loop's own previous command, "
        "'measured' the published 0 (Table 1 as printed: the integrator never closes).")
    windup_horizon_s: float = param(
        0.125, "Anti-wind-up: the integrated velocity command stays within max_acceleration "
        "x this of the observed velocity, so a plant that does not follow (e.g. before its "
        "/wheel_cmd subscription has matched) cannot wind it up into a lurch. 0.1 m/s with "
        "the default limits; normal runs stay within 0.025 m/s and 0.05 rad/s of it.",
        0.01, 10.0)

    def __post_init__(self) -> None:
        if self.yaw_acceleration_feedback not in YAW_ACCELERATION_FEEDBACK:
            raise ParameterError("yaw_acceleration_feedback must be 'command' or 'measured', "
                                 f"got {self.yaw_acceleration_feedback!r}")
        super().__post_init__()

    @property
    def loop_rate_hz(self) -> float:
        """The acceleration loop's rate."""
        return self.acceleration_rate_hz


@dataclass(frozen=True, kw_only=True)
class PidBaselineConfig(GoalConfig, LoopConfig):
    """pid_baseline's parameters (its own, the goal ones and the shared loop ones)."""

    rate_hz: float = param(50.0, "PID tick rate in sim time (Hz).", 5.0, 1000.0)
    kp: float = param(1.2, "Proportional gain (1/s).", 0.01, 50.0)
    ki: float = param(0.1, "Integral gain (1/s^2).", 0.0, 50.0)
    kd: float = param(0.05, "Derivative gain on the measurement (dimensionless).", 0.0, 10.0)
    integral_limit: float = param(
        0.05, "Clamp of each axis' error integral (m s).", 0.0, 10.0)

    def __post_init__(self) -> None:
        LoopConfig.__post_init__(self)
        GoalConfig.__post_init__(self)
        _ = self.gains  # validates the gains at start-up

    @property
    def loop_rate_hz(self) -> float:
        """The PID's own rate."""
        return self.rate_hz

    @property
    def gains(self) -> PidGains:
        """The PID gains."""
        return PidGains(self.kp, self.ki, self.kd, self.integral_limit)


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
    stream_max_gap_s: float = param(
        0.25, "A sensor sample stamped more than this after the newest one taken is held "
        "(stamp_jump) and taken only when the next sample continues from it: one stamp far "
        "in the future is never used (docs/faults.md, stray and foreign samples).", 0.01, 60.0)
    publisher_handover_samples: int = param(
        25, "Each sensor topic follows the publisher its stream started with (by its "
        "sequence numbers) and drops the samples of any other (foreign_publisher); after "
        "this many samples in a row of one other publisher, none of the followed one "
        "between them, that one is followed (a restarted driver).", 1, 100000)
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


@dataclass(frozen=True, kw_only=True)
class ArmControllerConfig(LockstepParam, RobotConfigParam):
    """arm_controller's parameters (config/arm.yaml)."""

    rate_hz: float = param(50.0, "Command rate of /arm_cmd (sim time).", 1.0, 500.0)
    gain: float = param(0.5, "Prop. 1 step fraction per iteration, in (0, 1].", 0.01, 1.0)
    damping_m: float = param(0.01, "Damped least-squares lambda (m).", 1e-5, 1.0)
    plane_tolerance_m: float = param(
        0.001, "Largest accepted |point.y|: the arm moves in its x-z plane only.", 0.0, 0.1)
    arrived_rad: float = param(
        0.002, "An arm has arrived when every joint is this close to its goal.", 1e-5, 0.5)


def _triple(values: Sequence[float]) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f"expected three per-axis values (x, y, yaw), got {list(values)}")
    return (float(values[0]), float(values[1]), float(values[2]))
