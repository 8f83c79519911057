"""Pacing simulated time against wall time, and output decimation (no ROS).

The plant owns the clock: it takes as many fixed physics steps as make sim time follow
``rtf`` times the elapsed wall time, publishing /clock as it goes. When the machine cannot
keep up, it takes at most ``max_steps_per_call`` steps per call and re-anchors, so it
runs slower than asked rather than in ever longer bursts (the achieved real-time factor is
reported in /diagnostics).
"""

from __future__ import annotations

import math

#: Shortest timer period used (s): rclpy timers hold about 1 kHz.
MIN_PERIOD_S = 1e-3


def steps_per_sample(rate_hz: float, time_step_s: float) -> int:
    """Physics steps between two samples of a ``rate_hz`` output (at least 1).

    Output rates are rounded to a whole number of steps, so samples are exactly evenly
    spaced in sim time: the achieved rate is ``1 / (steps * time_step_s)``.

    Example:
        >>> steps_per_sample(250.0, 0.002), steps_per_sample(100.0, 0.002)
        (2, 5)
    """
    if not (rate_hz > 0.0 and time_step_s > 0.0):
        raise ValueError(f"rate and step must be positive, got {rate_hz}, {time_step_s}")
    return max(1, round(1.0 / (rate_hz * time_step_s)))


class Pacer:
    """Counts the physics steps due at a wall time.

    Args:
        time_step_s: the fixed physics step (s).
        rtf: the real-time factor to follow; 0 runs as fast as possible, in batches of
            ``max_steps_per_call`` steps.
        max_steps_per_call: upper bound on the steps taken in one call.
    """

    def __init__(self, time_step_s: float, rtf: float, *, max_steps_per_call: int = 25) -> None:
        if not (time_step_s > 0.0 and rtf >= 0.0 and math.isfinite(rtf)):
            raise ValueError(f"need time_step_s > 0 and finite rtf >= 0, got {time_step_s}, {rtf}")
        if max_steps_per_call < 1:
            raise ValueError("max_steps_per_call must be at least 1")
        self.time_step_s = time_step_s
        self.rtf = rtf
        self.max_steps_per_call = max_steps_per_call
        self._anchor: tuple[float, float] | None = None  # (wall s, sim s)

    def steps_due(self, wall_s: float, sim_s: float) -> int:
        """Steps to take now so that sim time ``sim_s`` catches up with the wall clock."""
        if self.rtf == 0.0:
            return self.max_steps_per_call
        if self._anchor is None:
            self._anchor = (wall_s, sim_s)
        wall0, sim0 = self._anchor
        target = sim0 + self.rtf * (wall_s - wall0)
        due = math.floor((target - sim_s) / self.time_step_s + 1e-9)
        if due > self.max_steps_per_call:
            # Too far behind: give up on the lost time instead of bursting.
            due = self.max_steps_per_call
            self._anchor = (wall_s, sim_s + due * self.time_step_s)
        return max(due, 0)

    def period_s(self) -> float:
        """Wall period (s) at which to call :meth:`steps_due`: one step's worth of wall time,
        but at most 1 kHz, the practical limit of an rclpy timer. With ``rtf`` = 0 the
        1 ms timer is always due, so batches run back to back with the executor's other
        work (subscriptions) in between."""
        if self.rtf == 0.0:
            return MIN_PERIOD_S
        return max(self.time_step_s / self.rtf, MIN_PERIOD_S)
