"""The paper's second-order three-cascade controller (Props. 5-7, Table 1), pure numpy.

Three stateful loop classes, one per node, each updated at its own rate with an explicit
``dt``. The coupling between them is exactly Table 1's order:

=====  ========================  ===========================================  ============
step   equation                  what it computes here                        loop
=====  ========================  ===========================================  ============
1      eq (33), Prop. 5          wheel-angle goal Phi_{t+1} from the pose      position
                                 error (inverse kinematics)
1->2   Table 1 feedback 1        wheel-rate reference dPhi_{t+1}/dt            position
2      eq (39), Prop. 6          Cartesian velocity reference u'_{t+1}         velocity
2->3   Table 1 feedback 2        acceleration reference du'_{t+1}/dt           velocity
3      eq (44), Prop. 7          wheel accelerations Phi''_{t+1}               acceleration
4      eq (45), Prop. 7          Cartesian acceleration u''_{t+1}              acceleration
4->5   Table 1 feedback 3        velocity command: trapezoid integral of       acceleration
                                 u''_{t+1} (eq 25)
5      eq (38), Prop. 6          wheel-rate command Phi'_{t+1} -> /wheel_cmd   acceleration
5->6   Table 1 feedback 4        wheel-angle increment: integral of Phi'       position
6      eq (34), Prop. 5          predicted pose u_{t+1}                        position
=====  ========================  ===========================================  ============

Reading of Table 1 (docs/equations.md, "Cascade"): the paper writes predictions and
local references with the same ``t+1`` subscript (PAPER_NOTES 10). Here every ``t+1``
quantity is the loop's prediction for its next tick, and it is the next inner loop's
local reference. The two derivative couplings (feedbacks 1 and 2) are backward
differences whose newest point is the prediction: ``(X_{t+1} - X_hat_t) / tau``, over the
loop's own horizon ``tau`` (:attr:`FeedbackForm.HORIZON`). As printed they differentiate
the observations alone (:attr:`FeedbackForm.PRINTED`, which never moves the robot from
rest). The other departures from the printed method are parameters too: the horizons
(one period is literal), how the limits apply (``limits.LimitMode``; none is literal),
the approach bound (``decel_fraction`` 0 is literal), the relaxation ``accel_gain`` of
step 3 (1 is literal) and which of the axes the observed acceleration measures.
docs/equations.md "The departures from the printed method" lists them, and
docs/ablation.md measures each on the plant.

Vectors ``u`` are world-frame (``odom``) ``(x, y, yaw)``; wheel-space quantities are
(4,). The world error is rotated into ``base_link`` with the fused yaw before the
inverse kinematics (PAPER_NOTES 2). The per-axis limits are the base's, so every loop
applies them along ``base_link``'s axes at the fused yaw (``limits.AxisLimits``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, check_dt, finite_vector
from omni_humanoid_core.convergence import ConvergenceCriterion
from omni_humanoid_core.kinematics import (
    BaseKinematics,
    rotate_body_to_world,
    rotate_world_to_body,
    wrap_angle,
)
from omni_humanoid_core.limits import AxisLimits

#: Def. 4 (eq 46) for the inner loops' converged flag on /diagnostics: the velocity
#: reference met within 1 mm/s, the acceleration command within 10 mm/s^2.
VELOCITY_CONVERGED = ConvergenceCriterion(eps_rel=0.0, eps_abs=1e-3)
ACCELERATION_CONVERGED = ConvergenceCriterion(eps_rel=0.0, eps_abs=1e-2)


class FeedbackForm(Enum):
    """How feedbacks 1 and 2 of Table 1 differentiate (docs/equations.md, "Cascade")."""

    #: ``(X_{t+1} - X_hat_t) / tau``: from the observation to the loop's prediction over
    #: the horizon tau (the default).
    HORIZON = "horizon"
    #: As printed: ``(3 X_hat_t - 4 X_hat_{t-1} + X_hat_{t-2}) / dt``, a derivative of the
    #: observations alone, so the step's prediction never reaches the next loop.
    PRINTED = "printed"


@dataclass
class PrintedDerivative:
    """Table 1 feedbacks 1-2 as printed: ``(3 x_t - 4 x_{t-1} + x_{t-2}) / dt``.

    The denominator is the printed ``dt``; the exact three-point backward difference on
    uniform steps has ``2 dt`` (PAPER_NOTES 3), so this is twice the observed rate. Zero
    until three samples have been seen.

    Example:
        >>> d = PrintedDerivative()
        >>> [d.update(np.array([x]), 0.1).tolist() for x in (0.0, 1.0, 2.0)]
        [[0.0], [0.0], [20.0]]
    """

    history: list[FloatArray] = field(default_factory=list)

    def update(self, value: FloatArray, dt: float) -> FloatArray:
        """Add the newest observation; return the printed derivative in its unit per s."""
        check_dt(dt)
        self.history = [*self.history[-2:], np.array(value, dtype=np.float64)]
        if len(self.history) < 3:
            return np.zeros_like(self.history[-1])
        oldest, middle, newest = self.history
        # Table 1 feedbacks 1-2 as printed: (3 x_t - 4 x_{t-1} + x_{t-2}) / dt
        derivative: FloatArray = (3.0 * newest - 4.0 * middle + oldest) / dt
        return derivative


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
