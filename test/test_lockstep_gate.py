"""The plant's lockstep gate (omni_humanoid_sim.lockstep_gate): wait, start, give up."""

from __future__ import annotations

import math

import pytest

from omni_humanoid_sim.lockstep_gate import GateState, LockstepGate

MS = 1_000_000


def test_free_running_the_gate_is_always_open() -> None:
    gate = LockstepGate(timeout_s=1.0)
    assert [gate.check(None, now_s=t) for t in (0.0, 10.0)] == [GateState.OPEN] * 2
    assert gate.deadline_s() is None and gate.waiting_for_ns is None and gate.fault == ""


def test_each_tick_waits_for_its_own_command() -> None:
    gate = LockstepGate(timeout_s=1.0)
    gate.command(0)
    assert gate.check(0, now_s=5.0) is GateState.OPEN
    assert gate.check(4 * MS, now_s=5.0) is GateState.WAITING
    assert gate.waiting_for_ns == 4 * MS and gate.deadline_s() == 6.0
    assert gate.check(4 * MS, now_s=5.9) is GateState.WAITING
    assert gate.deadline_s() == 6.0  # the same wait: its start is kept
    gate.command(4 * MS)
    assert gate.check(4 * MS, now_s=5.95) is GateState.OPEN and gate.deadline_s() is None
    assert gate.check(8 * MS, now_s=5.96) is GateState.WAITING
    assert gate.deadline_s() == pytest.approx(6.96)  # a new tick starts a new wait


def test_before_the_first_command_the_wait_starts_over() -> None:
    gate = LockstepGate(timeout_s=5.0)
    assert gate.check(0, now_s=0.0) is GateState.WAITING
    assert gate.check(0, now_s=5.0) is GateState.STARTING
    assert gate.deadline_s() == 10.0 and gate.fault == ""
    assert gate.check(0, now_s=7.0) is GateState.WAITING


def test_a_chain_that_stops_answering_stalls_the_gate_with_the_reason() -> None:
    gate = LockstepGate(timeout_s=5.0)
    gate.command(12_340 * MS)
    assert gate.check(12_344 * MS, now_s=100.0) is GateState.WAITING
    assert gate.check(12_344 * MS, now_s=105.0) is GateState.STALLED
    assert gate.fault == ("lockstep: no /wheel_cmd stamped 12.344 s after 5.0 s (wall); "
                          "the last one was stamped 12.340 s; ending the run")


@pytest.mark.parametrize("timeout_s", [0.0, -1.0, math.inf, math.nan])
def test_a_bad_timeout_is_refused(timeout_s: float) -> None:
    with pytest.raises(ValueError, match="timeout_s"):
        LockstepGate(timeout_s)
