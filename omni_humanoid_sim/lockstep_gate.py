"""The plant's lockstep gate: may it step on from this command tick? Pure Python.

In lockstep (docs/lockstep.md) the plant steps on from a command tick ``t`` only once the
/wheel_cmd stamped ``t`` has arrived. :class:`LockstepGate` remembers the newest command,
which one a step waits for and since when (wall time), and says at each check
(:class:`GateState`):

* ``OPEN``: no command is due at this step, or it has arrived: step on;
* ``WAITING``: wait for it, at most until :meth:`LockstepGate.deadline_s`;
* ``STARTING``: ``timeout_s`` passed before the first command ever came: the chain is
  still coming up (the run starts with the first goal), so the wait starts over;
* ``STALLED``: ``timeout_s`` passed after the first command: the chain stopped answering;
  :attr:`LockstepGate.fault` says which command was waited for, and the run ends.
"""

from __future__ import annotations

import math
from enum import Enum


class GateState(Enum):
    """What the plant does at one check of the gate (module docstring)."""

    OPEN = "open"
    WAITING = "waiting"
    STARTING = "starting"
    STALLED = "stalled"


class LockstepGate:
    """The wait for each command tick's /wheel_cmd, and when to give up.

    Args:
        timeout_s: wall time to wait for one command (s).

    Raises:
        ValueError: for a non-positive or non-finite ``timeout_s``.

    Example:
        >>> gate = LockstepGate(timeout_s=5.0)
        >>> gate.check(None, now_s=0.0)  # free-running, or no command due at this step
        <GateState.OPEN: 'open'>
        >>> gate.check(4_000_000, now_s=10.0), gate.deadline_s()
        (<GateState.WAITING: 'waiting'>, 15.0)
        >>> gate.command(4_000_000)
        >>> gate.check(4_000_000, now_s=10.1), gate.deadline_s()
        (<GateState.OPEN: 'open'>, None)
        >>> gate.check(8_000_000, now_s=10.2), gate.check(8_000_000, now_s=15.2)
        (<GateState.WAITING: 'waiting'>, <GateState.STALLED: 'stalled'>)
        >>> for part in gate.fault.split("; "): print(part)
        lockstep: no /wheel_cmd stamped 0.008 s after 5.0 s (wall)
        the last one was stamped 0.004 s
        ending the run
    """

    def __init__(self, timeout_s: float) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise ValueError(f"timeout_s must be positive and finite, got {timeout_s}")
        self.timeout_s = timeout_s
        #: The stamp of the newest valid /wheel_cmd (ns); None before the first.
        self.last_command_ns: int | None = None
        #: Why the run ends (STALLED), else empty.
        self.fault = ""
        self._waiting: tuple[int, float] | None = None  # (stamp ns, wall s since)

    @property
    def waiting_for_ns(self) -> int | None:
        """The stamp of the command waited for (ns), or None when not waiting."""
        return None if self._waiting is None else self._waiting[0]

    def command(self, stamp_ns: int) -> None:
        """A valid /wheel_cmd stamped ``stamp_ns`` (ns) arrived."""
        self.last_command_ns = stamp_ns

    def deadline_s(self) -> float | None:
        """The wall time (s) at which the current wait times out; None when not waiting."""
        return None if self._waiting is None else self._waiting[1] + self.timeout_s

    def check(self, needed_ns: int | None, now_s: float) -> GateState:
        """The state at wall time ``now_s`` (s) of a step that needs the command stamped
        ``needed_ns`` (ns; None: none needed)."""
        if needed_ns is None or self.last_command_ns == needed_ns:
            self._waiting = None
            return GateState.OPEN
        if self._waiting is None or self._waiting[0] != needed_ns:
            self._waiting = (needed_ns, now_s)
        waited_s = now_s - self._waiting[1]
        if waited_s < self.timeout_s:
            return GateState.WAITING
        if self.last_command_ns is None:
            self._waiting = (needed_ns, now_s)
            return GateState.STARTING
        self.fault = (f"lockstep: no /wheel_cmd stamped {needed_ns / 1e9:.3f} s after "
                      f"{waited_s:.1f} s (wall); the last one was stamped "
                      f"{self.last_command_ns / 1e9:.3f} s; ending the run")
        return GateState.STALLED
