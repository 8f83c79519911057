"""Pacing simulated time against wall time, output decimation, lockstep steps (no ROS).

The plant owns the clock: it takes as many fixed physics steps as make sim time follow
``rtf`` times the elapsed wall time, publishing /clock as it goes. When the machine cannot
keep up, it takes at most ``max_steps_per_call`` steps per call and re-anchors, so it
runs slower than asked rather than in ever longer bursts (the achieved real-time factor is
reported in /diagnostics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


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

    def wall_time_of(self, sim_s: float) -> float | None:
        """The wall time (s) at which sim time ``sim_s`` is due; None with ``rtf`` 0
        (always due) or before the first :meth:`steps_due` call."""
        if self.rtf == 0.0 or self._anchor is None:
            return None
        wall0, sim0 = self._anchor
        return wall0 + (sim_s - sim0) / self.rtf


@dataclass(frozen=True)
class Pace:
    """The pace achieved between two reads of a :class:`PaceMeter`.

    Attributes:
        steps_per_s: physics steps per second of wall time.
        real_time_factor: sim time stepped per second of wall time.
        slow: below 0.9 of the target real-time factor (never with target 0).
    """

    steps_per_s: float
    real_time_factor: float
    slow: bool


class PaceMeter:
    """The achieved pace since the previous read (the plant's /diagnostics).

    Args:
        time_step_s: the fixed physics step (s).
        target_rtf: the real-time factor asked for; 0: as fast as possible.
        wall_s: the wall time (s) of the start, at step 0.

    Example:
        >>> meter = PaceMeter(0.002, 1.0, wall_s=10.0)
        >>> meter.read(12.0, 800)
        Pace(steps_per_s=400.0, real_time_factor=0.8, slow=True)
    """

    def __init__(self, time_step_s: float, target_rtf: float, *, wall_s: float) -> None:
        self.time_step_s = time_step_s
        self.target_rtf = target_rtf
        self._last = (wall_s, 0)

    def read(self, wall_s: float, step_count: int) -> Pace:
        """The pace from the previous read (or the start) to ``step_count`` steps at wall
        time ``wall_s`` (s)."""
        wall0, steps0 = self._last
        self._last = (wall_s, step_count)
        steps_per_s = (step_count - steps0) / max(wall_s - wall0, 1e-9)
        achieved = steps_per_s * self.time_step_s
        return Pace(steps_per_s, achieved,
                    self.target_rtf > 0.0 and achieved < 0.9 * self.target_rtf)


class StepSchedule:
    """Which physics steps publish which outputs, and which wait for a command (lockstep).

    Rates are rounded to whole steps (:func:`steps_per_sample`). Outputs are published
    after the step that ends on their grid, and at step 0 (the start state). In lockstep
    the plant steps from a command tick (a multiple of the command period) only once the
    command stamped with that tick has arrived.

    Example:
        >>> s = StepSchedule(0.002, {"clock": 50.0, "truth": 250.0}, command_rate_hz=250.0)
        >>> s.outputs(0), s.outputs(2), s.outputs(10)
        (('clock', 'truth'), ('truth',), ('clock', 'truth'))
        >>> s.command_stamp_ns(4), s.command_stamp_ns(5)
        (8000000, None)
        >>> s.next_event_step(0), s.next_event_step(2)
        (2, 4)
    """

    def __init__(self, time_step_s: float, rates_hz: dict[str, float], *,
                 command_rate_hz: float | None = None) -> None:
        self.time_step_ns = round(time_step_s * 1e9)
        self._every = {name: steps_per_sample(rate, time_step_s)
                       for name, rate in rates_hz.items()}
        self._command_every = (None if command_rate_hz is None
                               else steps_per_sample(command_rate_hz, time_step_s))

    def stamp_ns(self, step_count: int) -> int:
        """The sim time (ns) after ``step_count`` steps."""
        return step_count * self.time_step_ns

    def outputs(self, step_count: int) -> tuple[str, ...]:
        """The outputs due after ``step_count`` steps, in the order given."""
        return tuple(name for name, every in self._every.items() if step_count % every == 0)

    def command_stamp_ns(self, step_count: int) -> int | None:
        """Lockstep: the stamp of the command that must have arrived before stepping on
        from ``step_count`` steps; None if this step needs none."""
        if self._command_every is None or step_count % self._command_every:
            return None
        return self.stamp_ns(step_count)

    def next_event_step(self, step_count: int) -> int:
        """The first step count after ``step_count`` that publishes an output or (in
        lockstep) waits for a command: the steps in between are taken in the same wake,
        since nothing can observe or change them (a command taken at that wake is the
        one they would have used)."""
        periods = list(self._every.values())
        if self._command_every is not None:
            periods.append(self._command_every)
        return min(step_count + every - step_count % every for every in periods)
