"""The paper's second-order three-cascade controller (Props. 5-7, Table 1): its order.

Three stateful loop classes, one per node, each updated at its own rate with an explicit
``dt``, pure numpy: :class:`~omni_humanoid_core.position_loop.PositionLoop` (Prop. 5),
:class:`~omni_humanoid_core.velocity_loop.VelocityLoop` (Prop. 6, step 2) and
:class:`~omni_humanoid_core.acceleration_loop.AccelerationLoop` (Prop. 7 and step 5).
The coupling between them is exactly Table 1's order:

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

Reading of Table 1 (docs/equations.md, "Cascade", "The reading of Table 1 implemented"):
the paper writes predictions and local references with the same ``t+1`` subscript. Here
every ``t+1`` quantity is the loop's prediction for its next tick, and it is the next
inner loop's local reference. The two derivative couplings (feedbacks 1 and 2) are
backward differences whose newest point is the prediction: ``(X_{t+1} - X_hat_t) / tau``,
over the loop's own horizon ``tau`` (:attr:`FeedbackForm.HORIZON`). As printed they
differentiate the observations alone (:attr:`FeedbackForm.PRINTED`, which never moves the
robot from rest). The other departures from the printed method are parameters too: the
horizons (one period is literal), how the limits apply (``limits.LimitMode``; none is
literal), the approach bound (``decel_fraction`` 0 is literal), the relaxation
``accel_gain`` of step 3 (1 is literal) and which of the axes the observed acceleration
measures. docs/equations.md "The departures from the printed method" lists them, and
docs/ablation.md measures each on the plant.

Vectors ``u`` are world-frame (``odom``) ``(x, y, yaw)``; wheel-space quantities are
(4,). The world error is rotated into ``base_link`` with the fused yaw before the
inverse kinematics (docs/equations.md, "Errata (base)": no yaw in K). The per-axis limits
are the base's, so every loop applies them along ``base_link``'s axes at the fused yaw
(``limits.AxisLimits``).

This module holds what the loops share: the form of feedbacks 1 and 2
(:class:`FeedbackForm`) and their printed derivative (:class:`PrintedDerivative`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from omni_humanoid_core.checks import FloatArray, check_dt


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
    uniform steps has ``2 dt`` (docs/equations.md, "Numerics": eq 19's denominator), so
    this is twice the observed rate. Zero until three samples have been seen.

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
