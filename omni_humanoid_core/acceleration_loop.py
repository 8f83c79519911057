"""Prop. 7 (eqs 44-45), Table 1 feedback 3 and step 5 (eq 38): the cascade's fastest loop.

From the velocity loop's acceleration reference to the wheel-rate command on /wheel_cmd.
:mod:`omni_humanoid_core.cascade` has Table 1's order and its reading (docs/equations.md,
"Cascade").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, check_dt, finite_vector
from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.kinematics import (
    BaseKinematics,
    rotate_body_to_world,
    rotate_world_to_body,
)
from omni_humanoid_core.limits import AxisLimits

#: Def. 4 (eq 46) for the loop's converged flag on /diagnostics: the acceleration command
#: met within 10 mm/s^2.
ACCELERATION_CONVERGED = ConvergenceCriterion(eps_rel=0.0, eps_abs=1e-2)


@dataclass
class AccelerationLoop:
    """Prop. 7 (eqs 44-45), feedback 3 and step 5 (eq 38): the fastest loop, to /wheel_cmd.

    State: the wheel accelerations Phi''_t (successive approximation of step 3), the
    previous Cartesian acceleration command (for the trapezoid) and the integrated
    velocity command.

    Args:
        kinematics: the base model.
        limits: per-axis limits on the acceleration command and the velocity command.
        accel_gain: relaxation of step 3 in (0, 1]; 1 is the paper's literal update.
        measured_axes: which of (x, y, yaw) the observed acceleration really measures.
            An accelerometer gives no yaw acceleration: for an unmeasured axis the loop
            takes its own previous command as u''_hat, so step 3 relaxes to the
            reference instead of integrating an error that never closes.
        windup_margin: (3,) per-axis bound (m/s, m/s, rad/s) on the integrated velocity
            command's distance from the observed velocity, when :meth:`update` is given
            it (anti-wind-up; None: no bound). A plant that does not follow, e.g. one
            whose /wheel_cmd subscription has not matched yet, then cannot wind the
            integral up into a lurch when it starts to follow.
    """

    kinematics: BaseKinematics
    limits: AxisLimits
    accel_gain: float
    measured_axes: tuple[bool, bool, bool] = (True, True, True)
    windup_margin: FloatArray | None = None
    wheel_accel: FloatArray = field(default_factory=lambda: np.zeros(4))
    accel_cmd_prev: FloatArray = field(default_factory=lambda: np.zeros(3))
    velocity_cmd: FloatArray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if not 0.0 < self.accel_gain <= 1.0:
            raise ValueError(f"accel_gain must be in (0, 1], got {self.accel_gain}")
        if self.windup_margin is not None:
            self.windup_margin = finite_vector(self.windup_margin, 3, "windup_margin")
            if np.any(self.windup_margin <= 0.0):
                raise ValueError(f"windup_margin must be positive, got {self.windup_margin}")

    def reset(self, velocity_world: ArrayLike | None = None) -> None:
        """Forget the state (after a fault or a stop); optionally start from a velocity."""
        self.wheel_accel = np.zeros(4)
        self.accel_cmd_prev = np.zeros(3)
        self.velocity_cmd = (
            np.zeros(3) if velocity_world is None
            else finite_vector(velocity_world, 3, "velocity_world")
        )

    def update(
        self, accel_ref_world: ArrayLike, accel_hat_world: ArrayLike, yaw_hat: float, dt: float,
        velocity_hat_world: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """One tick. Returns ``(wheel_rate_cmd (4,) rad/s, accel_cmd_world (3,))``.

        Args:
            accel_ref_world: (3,) u''_{t+1} from the velocity loop, odom.
            accel_hat_world: (3,) observed acceleration, odom.
            yaw_hat: fused yaw, rad.
            dt: time since the previous tick, s.
            velocity_hat_world: (3,) observed velocity, odom: with ``windup_margin``, the
                integrated velocity command stays within the margin of it.
        """
        a_ref = finite_vector(accel_ref_world, 3, "accel_ref_world")
        a_hat = np.where(self.measured_axes, finite_vector(accel_hat_world, 3, "accel_hat_world"),
                         self.accel_cmd_prev)
        if not math.isfinite(yaw_hat):
            raise ValueError(f"yaw_hat must be finite, got {yaw_hat}")
        check_dt(dt)
        inverse = self.kinematics.inverse_matrix
        # eq. (44), Prop. 7, Table 1 step 3:
        # Phi''_{t+1} = Phi''_t + (1/r) K+ (u''_{t+1} - u''_hat_t), relaxed by accel_gain.
        self.wheel_accel = self.wheel_accel + self.accel_gain * (
            inverse @ rotate_world_to_body(a_ref - a_hat, yaw_hat)
        )
        # eq. (45), Prop. 7, Table 1 step 4: u''_{t+1} = u''_t + r K (Phi''_{t+1} - Phi''_hat_t);
        # with Phi''_hat_t the image of u''_hat_t this is the forward map of Phi''_{t+1}.
        accel_hat_wheels = inverse @ rotate_world_to_body(a_hat, yaw_hat)
        accel_cmd = a_hat + rotate_body_to_world(
            self.kinematics.forward(self.wheel_accel - accel_hat_wheels), yaw_hat
        )
        limited = self.limits.apply_at_heading(accel_cmd, self.limits.max_acceleration,
                                               yaw_hat)
        # np.allclose's rule (rtol 1e-5, atol 1e-8) on three finite numbers, without its cost
        if not all(abs(lim - cmd) <= 1e-8 + 1e-5 * abs(cmd)
                   for lim, cmd in zip(limited.tolist(), accel_cmd.tolist(), strict=True)):
            # Keep the successive approximation inside the limits (no wind-up).
            self.wheel_accel = inverse @ rotate_world_to_body(limited, yaw_hat)
        # Table 1 feedback 3 (step 4 -> 5), eq. (25): u'_{t+1} = integral of u''_{t+1} dt
        velocity_cmd = self.velocity_cmd + 0.5 * dt * (limited + self.accel_cmd_prev)
        if self.windup_margin is not None and velocity_hat_world is not None:
            # Anti-wind-up (ours, not the paper's): no further than the margin from u'_hat.
            v_hat = finite_vector(velocity_hat_world, 3, "velocity_hat_world")
            velocity_cmd = np.clip(velocity_cmd, v_hat - self.windup_margin,
                                   v_hat + self.windup_margin)
        self.velocity_cmd = self.limits.apply_at_heading(
            velocity_cmd, self.limits.max_velocity, yaw_hat)
        self.accel_cmd_prev = limited
        # eq. (38), Prop. 6, Table 1 step 5: Phi'_{t+1} = Phi'_t + (1/r) K+ (u'_{t+1} - u'_t);
        # with Phi'_t the image of u'_t the increments cancel to (1/r) K+ u'_{t+1}.
        wheel_rate_cmd = inverse @ rotate_world_to_body(self.velocity_cmd, yaw_hat)
        return wheel_rate_cmd, limited
