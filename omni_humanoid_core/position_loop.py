"""Prop. 5 (eqs 33-34): the cascade's position loop, Table 1 steps 1 and 6, feedbacks 1 and 4.

From the goal and the estimated pose to the wheel-rate reference of the velocity loop and
the pose predicted one period ahead. :mod:`omni_humanoid_core.cascade` has Table 1's order
and its reading (docs/equations.md, "Cascade").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.cascade import FeedbackForm, PrintedDerivative
from omni_humanoid_core.checks import FloatArray, check_dt, finite_vector
from omni_humanoid_core.kinematics import (
    BaseKinematics,
    rotate_body_to_world,
    rotate_world_to_body,
    wrap_angle,
)
from omni_humanoid_core.limits import AxisLimits


@dataclass(frozen=True)
class PositionOutput:
    """One position-loop update.

    Attributes:
        wheel_angle_goal: (4,) rad, Phi_{t+1} of step 1.
        wheel_rate_ref: (4,) rad/s, dPhi_{t+1}/dt after limits (feedback 1 -> step 2).
        velocity_ref_world: (3,) the same reference in odom (m/s, m/s, rad/s).
        predicted_pose: (3,) u_{t+1} of step 6, the pose one period ahead.
        error_world: (3,) goal minus estimate, yaw wrapped.
    """

    wheel_angle_goal: FloatArray
    wheel_rate_ref: FloatArray
    velocity_ref_world: FloatArray
    predicted_pose: FloatArray
    error_world: FloatArray


@dataclass
class PositionLoop:
    """Prop. 5 (eqs 33-34): the slowest loop, from the goal to a wheel-rate reference.

    Args:
        kinematics: the base model.
        limits: per-axis velocity and acceleration limits.
        horizon_s: tau_position, the time over which feedback 1 asks to close the error.
        decel_fraction: the share of ``max_acceleration`` the approach profile plans
            to brake with, so the inner loops keep headroom; 0: no approach profile
            (the paper's).
        cross_track_horizon_s: with a segment start given, the part of the error across
            the straight segment is closed over this shorter time, so a disturbance does
            not bend the path (the robot returns to the segment rather than heading for
            the goal from wherever it was pushed). None: the paper's plain goal error.
        feedback_form: feedback 1's derivative; PRINTED differentiates the observed
            wheel angles (from the estimated pose's increments: the loop reads no
            encoders) and ignores step 1's goal, as Table 1 prints it.
    """

    kinematics: BaseKinematics
    limits: AxisLimits
    horizon_s: float
    decel_fraction: float = 0.7
    cross_track_horizon_s: float | None = None
    feedback_form: FeedbackForm = FeedbackForm.HORIZON
    _observed_angles: FloatArray = field(default_factory=lambda: np.zeros(4))
    _last_pose: FloatArray | None = None
    _printed: PrintedDerivative = field(default_factory=PrintedDerivative)

    def __post_init__(self) -> None:
        if not self.horizon_s > 0.0:
            raise ValueError(f"horizon_s must be positive, got {self.horizon_s}")
        if self.cross_track_horizon_s is not None and not (
                0.0 < self.cross_track_horizon_s <= self.horizon_s):
            raise ValueError("cross_track_horizon_s must be in (0, horizon_s], got "
                             f"{self.cross_track_horizon_s}")
        if not 0.0 <= self.decel_fraction <= 1.0:
            raise ValueError(f"decel_fraction must be in [0, 1], got {self.decel_fraction}")

    def update(
        self, goal: ArrayLike, pose_hat: ArrayLike, wheel_angles_hat: ArrayLike, dt: float,
        segment_start: ArrayLike | None = None, feed_forward: ArrayLike | None = None,
    ) -> PositionOutput:
        """One tick: goal (3,) and estimated pose (3,) in odom, measured wheel angles (4,).

        ``dt`` is this loop's period, used by step 6's one-period prediction.
        ``segment_start`` (2,): where the straight segment to the goal began (the previous
        goal, or the start), for the cross-track term.
        ``feed_forward`` (3,): with a reference (``core.reference``), ``goal`` is its pose
        now and this its velocity in odom, added to feedback 1; the reference is feasible,
        so the approach limit is not applied (only the velocity limits).
        """
        goal_v = finite_vector(goal, 3, "goal")
        pose = finite_vector(pose_hat, 3, "pose_hat")
        phi_hat = finite_vector(wheel_angles_hat, 4, "wheel_angles_hat")
        check_dt(dt)
        error = goal_v - pose
        error[2] = wrap_angle(float(error[2]))
        yaw = float(pose[2])
        inverse = self.kinematics.inverse_matrix
        # eq. (33), Prop. 5, Table 1 step 1: Phi_{t+1} = Phi_hat_t + (1/r) K+ (u_ref - u_hat_t)
        wheel_angle_goal = phi_hat + inverse @ rotate_world_to_body(error, yaw)
        if self.feedback_form is FeedbackForm.PRINTED:
            # Table 1 feedback 1 as printed: (3 Phi_hat_t - 4 Phi_hat_{t-1} + Phi_hat_{t-2})
            # / dt of the observed wheel angles.
            rate_unlimited = self._printed.update(self._observe_angles(pose), dt)
        else:
            # Table 1 feedback 1 (step 1 -> 2): dPhi_{t+1}/dt, backward difference from
            # the observed angle to the goal over the horizon tau_position.
            rate_unlimited = (wheel_angle_goal - phi_hat) / self.horizon_s
        # The limits are the base's, so they apply along the body axes (core.limits).
        velocity_body = self.kinematics.forward(rate_unlimited)
        if feed_forward is None:
            budget = self._approach_limit(rotate_world_to_body(error, yaw))
        else:
            velocity_body += rotate_world_to_body(
                finite_vector(feed_forward, 3, "feed_forward"), yaw)
            budget = np.asarray(self.limits.max_velocity, dtype=np.float64)
        cross = np.zeros(3)
        if segment_start is not None and self.cross_track_horizon_s is not None:
            across = np.zeros(3)
            across[:2] = self._across_segment(
                finite_vector(segment_start, 2, "segment_start"), goal_v[:2], pose[:2])
            across = rotate_world_to_body(across, yaw)
            # The across-segment part is closed over the shorter horizon and gets up to
            # half of each velocity limit first; the rest goes along the segment.
            velocity_body -= across / self.horizon_s
            cross = self.limits.apply(across / self.cross_track_horizon_s,
                                      0.5 * np.asarray(self.limits.max_velocity))
            budget = np.maximum(budget - np.abs(cross), 1e-9)
        velocity_body = self.limits.apply(velocity_body, budget) + cross
        velocity_world = rotate_body_to_world(velocity_body, yaw)
        wheel_rate_ref = inverse @ velocity_body
        # Table 1 feedback 4 (5 -> 6), eq. (25): Phi_{t+1} - Phi_hat_t = integral of the
        # rate over one period; eq. (34), Prop. 5, step 6: u_{t+1} = u_t + r K (...)
        increment_body = self.kinematics.forward(wheel_rate_ref * dt)
        predicted = pose + rotate_body_to_world(increment_body, yaw)
        return PositionOutput(
            wheel_angle_goal=wheel_angle_goal,
            wheel_rate_ref=wheel_rate_ref,
            velocity_ref_world=velocity_world,
            predicted_pose=predicted,
            error_world=error,
        )

    def _observe_angles(self, pose: FloatArray) -> FloatArray:
        """The observed wheel angles Phi_hat_t, accumulated from the pose increments
        (eq 31's map, J R(yaw)^T du), starting at zero."""
        if self._last_pose is not None:
            step = pose - self._last_pose
            step[2] = wrap_angle(float(step[2]))
            self._observed_angles = self._observed_angles + self.kinematics.inverse_matrix @ (
                rotate_world_to_body(step, float(pose[2])))
        self._last_pose = pose.copy()
        return self._observed_angles

    @staticmethod
    def _across_segment(start: FloatArray, goal: FloatArray, position: FloatArray
                        ) -> FloatArray:
        """The part of ``goal - position`` perpendicular to the segment start -> goal (2,)."""
        direction = goal - start
        length = float(np.linalg.norm(direction))
        if length < 1e-9:
            return np.zeros(2)
        unit = direction / length
        error = goal - position
        across: FloatArray = error - unit * float(unit @ error)
        return across

    def _approach_limit(self, error: FloatArray) -> FloatArray:
        """Per-axis speed bound along the body axes, given the error in ``base_link``: the
        velocity limit, and the speed from which the axis can still stop within its
        remaining error at ``decel_fraction * max_acceleration``."""
        v_max = np.asarray(self.limits.max_velocity)
        if self.decel_fraction == 0.0:
            return np.asarray(v_max, dtype=np.float64)
        a_brake = self.decel_fraction * np.asarray(self.limits.max_acceleration)
        stopping = np.sqrt(2.0 * a_brake * np.abs(error))
        bound: FloatArray = np.maximum(np.minimum(v_max, stopping), 1e-9)
        return bound
