"""Prop. 6, step 2 (eq 39) and Table 1 feedback 2: the cascade's velocity loop.

From the position loop's wheel-rate reference to the acceleration reference of the
acceleration loop. :mod:`omni_humanoid_core.cascade` has Table 1's order and its reading
(docs/equations.md, "Cascade").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from numpy.typing import ArrayLike

from omni_humanoid_core.cascade import FeedbackForm, PrintedDerivative
from omni_humanoid_core.checks import FloatArray, finite_vector
from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.kinematics import (
    BaseKinematics,
    rotate_body_to_world,
    rotate_world_to_body,
)
from omni_humanoid_core.limits import AxisLimits

#: Def. 4 (eq 46) for the loop's converged flag on /diagnostics: the velocity reference
#: met within 1 mm/s.
VELOCITY_CONVERGED = ConvergenceCriterion(eps_rel=0.0, eps_abs=1e-3)


@dataclass
class VelocityLoop:
    """Prop. 6, step 2 (eq 39) and feedback 2: wheel-rate reference to acceleration reference.

    Args:
        kinematics: the base model.
        limits: per-axis limits; the acceleration reference is scaled within them.
        horizon_s: tau_velocity of feedback 2.
        feedback_form: feedback 2's derivative; PRINTED differentiates the observed
            velocity and ignores step 2's prediction, as Table 1 prints it.
    """

    kinematics: BaseKinematics
    limits: AxisLimits
    horizon_s: float
    feedback_form: FeedbackForm = FeedbackForm.HORIZON
    _printed: PrintedDerivative = field(default_factory=PrintedDerivative)

    def __post_init__(self) -> None:
        if not self.horizon_s > 0.0:
            raise ValueError(f"horizon_s must be positive, got {self.horizon_s}")

    def update(
        self, wheel_rate_ref: ArrayLike, velocity_hat_world: ArrayLike, yaw_hat: float,
        velocity_feed_forward: ArrayLike | None = None,
        accel_feed_forward: ArrayLike | None = None, dt: float | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """One tick. Returns ``(velocity_ref_world, accel_ref_world)``, each (3,).

        Args:
            wheel_rate_ref: (4,) rad/s, dPhi_{t+1}/dt from the position loop.
            velocity_hat_world: (3,) observed (vx, vy, wz) in odom.
            yaw_hat: fused yaw, rad.
            velocity_feed_forward: (3,) with a reference: how much its velocity changed
                since the position loop's tick (the position loop runs 5x slower).
            accel_feed_forward: (3,) with a reference: its acceleration now, added to
                feedback 2.
            dt: time since the previous tick, s; needed by the PRINTED feedback form.
        """
        rate_ref = finite_vector(wheel_rate_ref, 4, "wheel_rate_ref")
        v_hat = finite_vector(velocity_hat_world, 3, "velocity_hat_world")
        if not math.isfinite(yaw_hat):
            raise ValueError(f"yaw_hat must be finite, got {yaw_hat}")
        rate_hat = self.kinematics.inverse(rotate_world_to_body(v_hat, yaw_hat))
        # eq. (39), Prop. 6, Table 1 step 2: u'_{t+1} = u'_t + r K (Phi'_{t+1} - Phi'_hat_t)
        velocity_ref = v_hat + rotate_body_to_world(
            self.kinematics.forward(rate_ref - rate_hat), yaw_hat
        )
        if velocity_feed_forward is not None:
            velocity_ref += finite_vector(velocity_feed_forward, 3, "velocity_feed_forward")
        velocity_ref = self.limits.apply_at_heading(velocity_ref, self.limits.max_velocity,
                                                    yaw_hat)
        if self.feedback_form is FeedbackForm.PRINTED:
            if dt is None:
                raise ValueError("the printed feedback form needs dt")
            # Table 1 feedback 2 as printed: (3 u'_hat_t - 4 u'_hat_{t-1} + u'_hat_{t-2}) / dt
            accel_ref = self._printed.update(v_hat, dt)
        else:
            # Table 1 feedback 2 (step 2 -> 3): u''_{t+1} = d/dt u'_{t+1}, backward
            # difference from the observed velocity to the prediction over tau_velocity.
            accel_ref = (velocity_ref - v_hat) / self.horizon_s
        if accel_feed_forward is not None:
            accel_ref += finite_vector(accel_feed_forward, 3, "accel_feed_forward")
        return velocity_ref, self.limits.apply_at_heading(
            accel_ref, self.limits.max_acceleration, yaw_hat)
