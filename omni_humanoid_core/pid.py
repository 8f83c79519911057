"""A conventional PID position controller: the baseline the cascade is compared against.

Per axis of the world-frame pose error (x, y, yaw): ``v = kp e + ki int(e) - kd d(pose)/dt``
(derivative on the measurement, so a new goal gives no derivative kick), with the
integral clamped (anti-windup). The velocity command then gets the same limits as the
cascade: a uniform scale into the per-axis velocity limits, and a rate limit so that its
change per step stays within the per-axis acceleration limits, both along the body axes
at the estimated yaw (``core.limits``). The node maps it to wheel rates with the same
inverse kinematics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, check_dt, finite_vector
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_core.limits import AxisLimits


@dataclass(frozen=True)
class PidGains:
    """Gains shared by the three axes; units 1/s, 1/s^2 and 1 (dimensionless)."""

    kp: float
    ki: float
    kd: float
    integral_limit: float

    def __post_init__(self) -> None:
        values = (self.kp, self.ki, self.kd, self.integral_limit)
        if not all(math.isfinite(v) and v >= 0.0 for v in values) or self.kp <= 0.0:
            raise ValueError(f"PID gains must be finite, non-negative, kp > 0: {values}")


@dataclass
class PidPositionController:
    """Stateful PID from (goal, pose) to a limited world-frame velocity command."""

    gains: PidGains
    limits: AxisLimits
    integral: FloatArray = field(default_factory=lambda: np.zeros(3))
    previous_pose: FloatArray | None = None
    velocity_cmd: FloatArray = field(default_factory=lambda: np.zeros(3))

    def reset(self) -> None:
        """Clear the integral, the derivative memory and the command."""
        self.integral = np.zeros(3)
        self.previous_pose = None
        self.velocity_cmd = np.zeros(3)

    def update(self, goal: ArrayLike, pose_hat: ArrayLike, dt: float,
               feed_forward: ArrayLike | None = None) -> FloatArray:
        """One step: goal and estimated pose (3,) in odom, dt in s; returns (3,) velocity.

        With a reference (``core.reference``), ``goal`` is its pose now and
        ``feed_forward`` (3,) its velocity, added to the PID's output: the baseline then
        tracks the same reference as the cascade, with a PID correction.
        """
        goal_v = finite_vector(goal, 3, "goal")
        pose = finite_vector(pose_hat, 3, "pose_hat")
        check_dt(dt)
        error = goal_v - pose
        error[2] = wrap_angle(float(error[2]))
        limit = self.gains.integral_limit
        self.integral = np.clip(self.integral + error * dt, -limit, limit)
        if self.previous_pose is None:
            pose_rate = np.zeros(3)
        else:
            delta = pose - self.previous_pose
            delta[2] = wrap_angle(float(delta[2]))
            pose_rate = delta / dt
        self.previous_pose = pose
        reference_rate = (np.zeros(3) if feed_forward is None
                          else finite_vector(feed_forward, 3, "feed_forward"))
        # The derivative of the error is reference_rate - pose_rate: with a fixed goal
        # (no reference) it is on the measurement alone, so a new goal gives no kick.
        raw = (reference_rate + self.gains.kp * error + self.gains.ki * self.integral
               + self.gains.kd * (reference_rate - pose_rate))
        yaw = float(pose[2])  # the limits are the base's: along its axes (core.limits)
        target = self.limits.apply_at_heading(raw, self.limits.max_velocity, yaw)
        step = self.limits.apply_at_heading(
            target - self.velocity_cmd, np.asarray(self.limits.max_acceleration) * dt, yaw)
        self.velocity_cmd = self.velocity_cmd + step
        return self.velocity_cmd.copy()
