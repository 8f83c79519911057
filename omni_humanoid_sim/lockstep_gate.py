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

With ``lockstep_wait_for_recorder`` the plant also waits for the recorder
(:class:`RecorderGate`, the same states but ``STARTING``): it steps at most
``lockstep_recorder_window_s`` past the recorder's /recorder/progress
(docs/lockstep.md#nothing-lost).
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


class RecorderGate:
    """The wait for the recorder (``lockstep_wait_for_recorder``): the plant steps to a
    stamp only while it is at most ``window_s`` past the recorder's progress, the time
    before which the recorder has taken every tick stream's messages
    (:mod:`omni_humanoid_core.recording_progress`); before the first progress, at most
    ``window_s`` past 0 (every stamp is 0 or later).

    Args:
        window_s: how far past the progress the plant may step (s of sim time).
        timeout_s: wall time to wait for progress (s).

    Raises:
        ValueError: for a non-positive or non-finite ``window_s`` or ``timeout_s``.

    Example:
        >>> gate = RecorderGate(window_s=0.2, timeout_s=5.0)
        >>> gate.check(200_000_000, now_s=0.0), gate.check(202_000_000, now_s=1.0)
        (<GateState.OPEN: 'open'>, <GateState.WAITING: 'waiting'>)
        >>> gate.progress(40_000_000); gate.check(202_000_000, now_s=1.5), gate.waits
        (<GateState.OPEN: 'open'>, 1)
        >>> round(gate.waited_s(now_s=9.0), 3)
        0.5
        >>> gate.check(242_000_000, now_s=2.0), gate.check(242_000_000, now_s=7.0)
        (<GateState.WAITING: 'waiting'>, <GateState.STALLED: 'stalled'>)
        >>> for part in gate.fault.split("; "): print(part)
        lockstep: no /recorder/progress past 0.040 s after 5.0 s (wall)
        the recorder has not taken the messages the plant would step to 0.242 s with
        ending the run
    """

    def __init__(self, window_s: float, timeout_s: float) -> None:
        for name, value in (("window_s", window_s), ("timeout_s", timeout_s)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value}")
        self.window_ns = round(window_s * 1e9)
        self.timeout_s = timeout_s
        #: The newest progress received (ns); None before the first.
        self.progress_ns: int | None = None
        #: How many times the plant waited for the recorder.
        self.waits = 0
        #: Why the run ends (STALLED), else empty.
        self.fault = ""
        self._waited_s = 0.0
        self._waiting: tuple[int, float] | None = None  # (stamp ns, wall s since)
        self._progress_since: tuple[int | None, float] = (None, 0.0)  # (progress, wall s)

    @property
    def waiting_for_ns(self) -> int | None:
        """The stamp the plant waits to step to (ns), or None when not waiting."""
        return None if self._waiting is None else self._waiting[0]

    def progress(self, stamp_ns: int) -> None:
        """The recorder published its progress ``stamp_ns`` (ns)."""
        self.progress_ns = stamp_ns

    def limit_ns(self) -> int:
        """The latest stamp the plant may step to now (ns)."""
        return (self.progress_ns or 0) + self.window_ns

    def waited_s(self, now_s: float) -> float:
        """Wall time (s) spent waiting for the recorder so far, the current wait included."""
        current = 0.0 if self._waiting is None else now_s - self._waiting[1]
        return self._waited_s + current

    def deadline_s(self) -> float | None:
        """The wall time (s) at which the current wait times out (``timeout_s`` after the
        wait began or the progress last moved); None when not waiting."""
        return None if self._waiting is None else self._progress_since[1] + self.timeout_s

    def check(self, next_ns: int, now_s: float) -> GateState:
        """The state at wall time ``now_s`` (s) of a step to the stamp ``next_ns`` (ns); a
        recorder whose progress moves, however little, is not given up on."""
        if next_ns <= self.limit_ns():
            if self._waiting is not None:
                self._waited_s += now_s - self._waiting[1]
                self._waiting = None
            return GateState.OPEN
        if self._waiting is None:
            self._waiting = (next_ns, now_s)
            self._progress_since = (self.progress_ns, now_s)
            self.waits += 1
        elif self._progress_since[0] != self.progress_ns:
            self._progress_since = (self.progress_ns, now_s)
        waited_s = now_s - self._progress_since[1]
        if waited_s < self.timeout_s:
            return GateState.WAITING
        taken = "none" if self.progress_ns is None else f"{self.progress_ns / 1e9:.3f} s"
        self.fault = (f"lockstep: no /recorder/progress past {taken} after {waited_s:.1f} s "
                      "(wall); the recorder has not taken the messages the plant would step "
                      f"to {next_ns / 1e9:.3f} s with; ending the run")
        return GateState.STALLED
