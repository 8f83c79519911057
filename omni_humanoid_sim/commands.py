"""Checking wheel and arm commands before they reach the physics (no ROS, no PyBullet).

A command is a list of joint names with one value each (rad/s for wheels, rad for
arms) and a stamp in sim time. Bad commands are rejected whole and counted by reason;
nothing of them is applied. Stamps: a zero stamp means "now" (hand-typed commands); any
other stamp older than the timeout, or more than the timeout ahead of sim time, is
rejected. The wheel command goes stale ``timeout_s`` of sim time after the last valid
command was received, and the wheels are then commanded to zero.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from enum import Enum

import numpy as np

from omni_humanoid_core.checks import FloatArray


class Rejection(Enum):
    """Why a command was rejected."""

    LENGTH_MISMATCH = "length_mismatch"  # len(name) != len(values)
    UNKNOWN_NAME = "unknown_name"        # a name that is not a commandable joint
    DUPLICATE_NAME = "duplicate_name"    # a joint named twice
    MISSING_NAME = "missing_name"        # a wheel command that does not name all wheels
    NON_FINITE = "non_finite"            # NaN or inf
    STALE = "stale"                      # stamp older than the timeout
    FUTURE = "future"                    # stamp more than the timeout ahead of sim time
    FOREIGN_PUBLISHER = "foreign_publisher"  # valid, but not from the followed publisher


def check_stamp(stamp_s: float, now_s: float, timeout_s: float) -> Rejection | None:
    """Reject stamps outside ``[now - timeout, now + timeout]``; 0 means "now".

    Example:
        >>> check_stamp(0.0, 5.0, 0.2) is None, check_stamp(4.7, 5.0, 0.2)
        (True, <Rejection.STALE: 'stale'>)
    """
    if stamp_s == 0.0:
        return None
    if stamp_s < now_s - timeout_s:
        return Rejection.STALE
    if stamp_s > now_s + timeout_s:
        return Rejection.FUTURE
    return None


def check_joint_values(
    names: Sequence[str], values: Sequence[float], allowed: Sequence[str], *, require_all: bool
) -> dict[str, float] | Rejection:
    """Validate a name/value command against the ``allowed`` joints.

    Args:
        names: joint names of the command.
        values: one value per name.
        allowed: the joints this command may name.
        require_all: if true, every allowed joint must be named exactly once.

    Returns:
        ``{name: value}`` for a valid command, otherwise the first reason for rejection.
    """
    if len(names) != len(values) or not names:
        return Rejection.LENGTH_MISMATCH
    if any(n not in allowed for n in names):
        return Rejection.UNKNOWN_NAME
    if len(set(names)) != len(names):
        return Rejection.DUPLICATE_NAME
    if require_all and set(names) != set(allowed):
        return Rejection.MISSING_NAME
    if not all(math.isfinite(v) for v in values):
        return Rejection.NON_FINITE
    return {n: float(v) for n, v in zip(names, values, strict=True)}


class WheelCommandGate:
    """The last valid wheel command, with a timeout in sim time.

    Args:
        wheel_names: the four wheels, in the order :meth:`rates` returns them.
        timeout_s: sim time after the last valid command at which the wheels stop (s).
    """

    def __init__(self, wheel_names: Sequence[str], timeout_s: float) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"timeout_s must be positive, got {timeout_s}")
        self.wheel_names = tuple(wheel_names)
        self.timeout_s = timeout_s
        self.rejected: Counter[Rejection] = Counter()
        self._rates = np.zeros(len(self.wheel_names))
        self._received_s: float | None = None

    def submit(self, names: Sequence[str], rates_rad_s: Sequence[float], stamp_s: float,
               now_s: float, *, foreign: bool = False) -> Rejection | None:
        """Offer a command received at sim time ``now_s``; returns the rejection, if any.

        ``foreign``: it comes from a publisher other than the one followed
        (``core.stream_gate.PublisherGate``): rejected, under the first other reason it
        has, else as ``foreign_publisher``.
        """
        result = check_stamp(stamp_s, now_s, self.timeout_s)
        if result is None:
            checked = check_joint_values(names, rates_rad_s, self.wheel_names, require_all=True)
            if isinstance(checked, Rejection):
                result = checked
            elif foreign:
                result = Rejection.FOREIGN_PUBLISHER
            else:
                self._rates = np.array([checked[n] for n in self.wheel_names])
                self._received_s = now_s
                return None
        self.rejected[result] += 1
        return result

    def timed_out(self, now_s: float) -> bool:
        """True before the first valid command and once the last one is stale."""
        return self._received_s is None or now_s - self._received_s > self.timeout_s

    def rates(self, now_s: float) -> FloatArray:
        """(4,) wheel rates to apply now (rad/s): the last command, or zeros if stale."""
        if self.timed_out(now_s):
            return np.zeros(len(self.wheel_names))
        return self._rates.copy()


class ArmCommandGate:
    """Validation of arm position commands (held until the next one: no timeout).

    Args:
        joint_names: the commandable arm joints.
        stamp_tolerance_s: the accepted stamp window around sim time (s).
    """

    def __init__(self, joint_names: Sequence[str], stamp_tolerance_s: float) -> None:
        self.joint_names = tuple(joint_names)
        self.stamp_tolerance_s = stamp_tolerance_s
        self.rejected: Counter[Rejection] = Counter()

    def submit(self, names: Sequence[str], positions_rad: Sequence[float], stamp_s: float,
               now_s: float) -> dict[str, float] | Rejection:
        """The targets ``{joint: rad}`` to apply, or the reason for rejection."""
        result = check_stamp(stamp_s, now_s, self.stamp_tolerance_s)
        checked = result or check_joint_values(names, positions_rad, self.joint_names,
                                               require_all=False)
        if isinstance(checked, Rejection):
            self.rejected[checked] += 1
        return checked


def rejection_values(wheels: WheelCommandGate, arms: ArmCommandGate) -> dict[str, str]:
    """The plant's /diagnostics values of rejected commands: ``rejected_commands`` (all)
    and one count per gate and reason (``rejected_wheel_stale``, ``rejected_arm_...``).

    Example:
        >>> wheels = WheelCommandGate(["fl", "fr", "rl", "rr"], 0.2)
        >>> wheels.submit(["fl"], [1.0], 0.0, 0.0)
        <Rejection.MISSING_NAME: 'missing_name'>
        >>> rejection_values(wheels, ArmCommandGate(["elbow"], 0.2))
        {'rejected_commands': '1', 'rejected_wheel_missing_name': '1'}
    """
    counts = {f"rejected_wheel_{r.value}": n for r, n in wheels.rejected.items()}
    counts |= {f"rejected_arm_{r.value}": n for r, n in arms.rejected.items()}
    return {"rejected_commands": str(sum(counts.values())),
            **{key: str(n) for key, n in sorted(counts.items())}}
