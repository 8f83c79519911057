"""The parameters every control loop and the PID baseline share (config/cascade.yaml ``/**``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from omni_humanoid_core.cascade import FeedbackForm
from omni_humanoid_core.kinematics import KinematicsMode
from omni_humanoid_core.limits import AxisLimits, LimitMode
from omni_humanoid_ros.params import LockstepParam, ParameterError, RobotConfigParam, param

MIN_ACCELERATION_RATE_HZ = 200.0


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


def _triple(values: Sequence[float]) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f"expected three per-axis values (x, y, yaw), got {list(values)}")
    return (float(values[0]), float(values[1]), float(values[2]))
