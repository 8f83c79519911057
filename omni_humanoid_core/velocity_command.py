"""Velocity commands (/cmd_vel, /cmd_vel_stamped), pure Python: validation, timeout, ramp.

A twist in ``base_link`` (m/s, m/s, rad/s; REP-103) bypasses the goal queue and becomes
the velocity loop's reference, below the position loop (docs/design.md#goals):

* :func:`validate_twist` accepts a command or raises :class:`VelocityCommandRejectedError`
  with a short ``reason`` (counted on /diagnostics): a NaN or inf in any of the six
  components, a frame other than ``base_link`` (or empty, for an unstamped Twist), or a
  planar component beyond its velocity limit by more than ``margin`` (a share of the
  limit) is rejected; a component beyond its limit but within the margin is clamped to
  it (per axis). The components a planar base cannot follow (linear z, angular x and y)
  are checked for finiteness and otherwise ignored.
* :class:`VelocityCommandFollower` holds the newest accepted command for ``timeout_s``
  of sim time; after that its target is zero. It ramps the velocity it gives towards
  the target per body axis under the acceleration and jerk limits, so a stream that
  stops brings the reference to rest within the timeout plus the braking time at the
  acceleration limit (``v / a_max`` plus one jerk ramp).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, check_dt, check_positive, finite_vector
from omni_humanoid_core.limits import AxisLimits

#: The body frame a twist is given in; an empty frame (Twist has none) means the same.
BODY_FRAME = "base_link"
#: The ramp is on its target within this (m/s or rad/s): it takes the target exactly.
LANDED = 1e-9


class VelocityCommandRejectedError(ValueError):
    """A velocity command that cannot be accepted.

    Attributes:
        reason: the diagnostics key: ``non_finite``, ``wrong_frame`` or ``out_of_range``.
    """

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def validate_twist(linear: Sequence[float], angular: Sequence[float], frame_id: str,
                   limits: AxisLimits, margin: float) -> FloatArray:
    """The planar body velocity (vx, vy, wz) of one command, or a rejection.

    Args:
        linear: (3,) linear velocity (m/s) in ``frame_id``.
        angular: (3,) angular velocity (rad/s) in ``frame_id``.
        frame_id: the header's frame; ``""`` (an unstamped Twist) is ``base_link``.
        limits: the per-axis velocity limits along the body axes.
        margin: a component up to ``(1 + margin)`` times its limit is clamped to the
            limit; beyond that the command is rejected (a share, e.g. 0.1).

    Returns:
        (3,) vx, vy (m/s), wz (rad/s), each within its limit.

    Raises:
        VelocityCommandRejectedError: for the reasons of the module docstring.
        ValueError: for a negative or non-finite ``margin``.

    Example:
        >>> limits = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
        >>> validate_twist((0.42, 0.0, 0.0), (0.0, 0.0, 0.5), "", limits, 0.1).tolist()
        [0.4, 0.0, 0.5]
        >>> try:
        ...     validate_twist((0.5, 0.0, 0.0), (0, 0, 0), "base_link", limits, 0.1)
        ... except VelocityCommandRejectedError as exc:
        ...     print(exc.reason, exc)
        out_of_range linear.x 0.500 exceeds its limit 0.400 by more than 10 %
    """
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin must be a non-negative share, got {margin}")
    values = [float(v) for v in (*linear, *angular)]
    if len(values) != 6:
        raise ValueError(f"a twist has 3 linear and 3 angular components, got {values}")
    if not all(math.isfinite(v) for v in values):
        raise VelocityCommandRejectedError("non_finite",
                                           f"command {values} has a non-finite component")
    if frame_id not in ("", BODY_FRAME):
        raise VelocityCommandRejectedError(
            "wrong_frame", f"command frame is {frame_id!r}; only {BODY_FRAME!r} is accepted")
    planar = np.array([values[0], values[1], values[5]])
    bound = np.asarray(limits.max_velocity, dtype=np.float64)
    for name, value, limit in zip(("linear.x", "linear.y", "angular.z"), planar, bound,
                                  strict=True):
        if abs(value) > limit * (1.0 + margin):
            raise VelocityCommandRejectedError(
                "out_of_range", f"{name} {value:.3f} exceeds its limit {limit:.3f} by more "
                f"than {100.0 * margin:g} %")
    clamped: FloatArray = np.clip(planar, -bound, bound)
    return clamped


@dataclass(frozen=True)
class VelocityStep:
    """One tick of :meth:`VelocityCommandFollower.step`.

    Attributes:
        velocity: (3,) the body velocity reference (m/s, m/s, rad/s in ``base_link``).
        streaming: a command younger than the timeout is held.
        engaged: the follower drives the base (streaming, or ramping down after it).
        finished: the tick at which the ramp came to rest after the stream ended: the
            goals take over again from here.
    """

    velocity: FloatArray
    streaming: bool
    engaged: bool
    finished: bool


class VelocityCommandFollower:
    """The newest command, its timeout and the ramp to it under the limits.

    Args:
        limits: per-axis velocity and acceleration limits along the body axes.
        max_jerk: per-axis jerk limits (m/s^3, m/s^3, rad/s^3).
        timeout_s: a command older than this (s of sim time) no longer holds: the
            target falls to zero.

    Raises:
        ValueError: for a non-positive timeout or jerk.

    Example:
        >>> limits = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
        >>> follower = VelocityCommandFollower(limits, (80.0, 80.0, 200.0), 0.5)
        >>> follower.command(0.0, [0.2, 0.0, 0.0])
        >>> [round(float(follower.step(0.1 * k, 0.1).velocity[0]), 3) for k in range(1, 5)]
        [0.08, 0.16, 0.2, 0.2]
        >>> follower.step(0.7, 0.1).streaming  # 0.7 s after the last command
        False
    """

    def __init__(self, limits: AxisLimits, max_jerk: Sequence[float], timeout_s: float
                 ) -> None:
        check_positive(timeout_s, "timeout_s")
        jerk = finite_vector(max_jerk, 3, "max_jerk")
        if not np.all(jerk > 0.0):
            raise ValueError(f"max_jerk must be positive, got {jerk.tolist()}")
        self.limits = limits
        self.max_jerk = jerk
        self.timeout_s = timeout_s
        self._target = np.zeros(3)
        self._last_command_s: float | None = None
        self._velocity = np.zeros(3)
        self._acceleration = np.zeros(3)
        self._engaged = False

    def command(self, t_s: float, velocity_body: ArrayLike,
                current_body: ArrayLike | None = None) -> None:
        """Hold ``velocity_body`` (3,), a command validated by :func:`validate_twist`,
        received at sim time ``t_s`` (s). ``current_body`` (3,): the base's velocity now,
        which the ramp of a stream that takes over starts from (within the velocity
        limits; ignored while a stream already drives); None: from rest."""
        self._target = finite_vector(velocity_body, 3, "velocity_body").copy()
        if not self._engaged and current_body is not None:
            bound = np.asarray(self.limits.max_velocity, dtype=np.float64)
            self._velocity = np.clip(finite_vector(current_body, 3, "current_body"),
                                     -bound, bound)
            self._acceleration = np.zeros(3)
        self._last_command_s = float(t_s)
        self._engaged = True

    def streaming(self, t_s: float) -> bool:
        """True while the newest command is at most ``timeout_s`` old at ``t_s`` (s)."""
        return (self._last_command_s is not None
                and t_s - self._last_command_s <= self.timeout_s)

    @property
    def engaged(self) -> bool:
        """The follower drives the base (a stream, or its ramp down, is under way)."""
        return self._engaged

    def step(self, t_s: float, dt: float) -> VelocityStep:
        """The velocity reference for the tick at ``t_s`` (s), ``dt`` (s) after the last.

        Per body axis the velocity moves to the target (the command while streaming,
        else zero) with an acceleration within ``max_acceleration``, changed by at most
        ``max_jerk * dt`` per tick and planned to come to zero as the velocity reaches
        the target (``a^2 / (2 j) + a dt / 2 = |error|``); it lands on the target rather
        than overshoot (at that tick the jerk may exceed its limit by up to one eighth: the
        remainder of an acceleration that is not a multiple of ``j dt``).
        """
        check_dt(dt)
        streaming = self.streaming(t_s)
        if not self._engaged:
            return VelocityStep(np.zeros(3), streaming, False, False)
        target = self._target if streaming else np.zeros(3)
        error = target - self._velocity
        a_max = np.asarray(self.limits.max_acceleration, dtype=np.float64)
        # The largest acceleration from which a jerk-limited ramp down, one step of
        # j dt per tick, still ends at the target: e = a^2 / (2 j) + a dt / 2.
        # Solved as 2 e / (sqrt(dt^2 / 4 + 2 e / j) + dt / 2): the difference form rounds a
        # tiny remaining error to a zero acceleration, and the ramp never lands.
        j = self.max_jerk
        braking = 2.0 * np.abs(error) / (np.sqrt(0.25 * dt * dt + 2.0 * np.abs(error) / j)
                                         + 0.5 * dt)
        wanted = np.sign(error) * np.minimum(np.minimum(a_max, braking), np.abs(error) / dt)
        change = np.clip(wanted - self._acceleration, -self.max_jerk * dt,
                         self.max_jerk * dt)
        self._acceleration = np.clip(self._acceleration + change, -a_max, a_max)
        velocity = self._velocity + self._acceleration * dt
        landed = (np.sign(target - velocity) != np.sign(error)) | (
            np.abs(target - velocity) < LANDED)
        velocity[landed] = target[landed]
        self._acceleration[landed] = 0.0
        self._velocity = velocity
        finished = not streaming and bool(np.all(velocity == 0.0))
        if finished:
            self._engaged = False
            self._acceleration = np.zeros(3)
        return VelocityStep(velocity.copy(), streaming, True, finished)

    def release(self) -> None:
        """Drop the command and the ramp at once (a stale input: the loops brake)."""
        self._target = np.zeros(3)
        self._last_command_s = None
        self._velocity = np.zeros(3)
        self._acceleration = np.zeros(3)
        self._engaged = False

    def braking_distance_m(self, speed: float, axis: int = 0) -> float:
        """Distance (m) the ramp covers from ``speed`` (m/s) to rest along ``axis``: at
        most ``v^2 / (2 a) + v a / (2 j)`` plus one tick's worth of ``v`` (the ramp
        starts at the tick after the timeout)."""
        a = float(self.limits.max_acceleration[axis])
        j = float(self.max_jerk[axis])
        v = abs(speed)
        return v * v / (2.0 * a) + v * a / (2.0 * j)
