"""The stream gates (core.stream_gate): one publisher followed, stamps that go on."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_humanoid_core.stream_gate import PublisherGate, StampGate


def test_the_followed_publisher_passes_with_losses() -> None:
    gate = PublisherGate(max_step=10, handover=5)
    numbers = [1, 2, 3, 5, 9, 19, 20]  # best effort: some lost, one gap of 10
    assert all(gate.admit(n) for n in numbers)
    assert gate.foreign == 0 and gate.handovers == 0


@settings(max_examples=200, deadline=None)
@given(owner_start=st.integers(1, 10_000), foreign_start=st.integers(1, 10_000),
       pattern=st.lists(st.booleans(), min_size=1, max_size=300))
def test_an_interleaved_second_publisher_is_dropped_whole(
        owner_start: int, foreign_start: int, pattern: list[bool]) -> None:
    """Two writers numbering from their own starts, interleaved in any order with at most
    ``handover - 1`` of the second in a row: every sample of the first (which came
    first) passes, no sample of the second does, unless its numbers happen to continue
    the first's within ``max_step``."""
    handover, max_step = 25, 50
    gate = PublisherGate(max_step=max_step, handover=handover)
    owner, foreign = owner_start, foreign_start
    assert gate.admit(owner)
    run = 0
    for is_foreign in pattern:
        if is_foreign and run < handover - 1:
            foreign += 1
            run += 1
            overlaps = owner < foreign <= owner + max_step
            assert gate.admit(foreign) is overlaps
            if overlaps:
                return  # numbers that continue the followed series cannot be told apart
        else:
            owner += 1
            run = 0
            assert gate.admit(owner)


def test_a_restarted_publisher_is_followed_after_the_handover() -> None:
    gate = PublisherGate(max_step=1000, handover=25)
    for n in range(1, 5001):
        assert gate.admit(n)
    restarted = [gate.admit(n) for n in range(1, 40)]  # the driver came back, from 1
    assert restarted == [False] * 24 + [True] * 15
    assert gate.handovers == 1 and gate.foreign == 24


def test_a_replay_interleaved_with_the_live_stream_is_never_handed_over() -> None:
    gate = PublisherGate(max_step=1000, handover=25)
    live, replay = 8000, 3000
    for _ in range(2000):  # 8 s at 250 Hz, one replayed sample after each live one
        live, replay = live + 1, replay + 1
        assert gate.admit(live)
        assert not gate.admit(replay)
    assert gate.foreign == 2000 and gate.handovers == 0


def test_unnumbered_samples_pass_and_bad_parameters_raise() -> None:
    assert PublisherGate().admit(None)
    with pytest.raises(ValueError, match="handover"):
        PublisherGate(handover=0)
    with pytest.raises(ValueError, match="max_gap_s"):
        StampGate(max_gap_s=0.0)


@pytest.mark.parametrize(("stray", "outcome"), [
    (1.004, StampGate.OUT_OF_ORDER),  # the same stamp as the newest
    (1.000, StampGate.OUT_OF_ORDER),
    (-5.0, StampGate.OUT_OF_ORDER),  # far in the past
    (1.006, StampGate.TAKEN),  # between two regular ones: for the content checks
    (1e6, StampGate.STAMP_JUMP),  # far in the future
])
def test_one_stray_stamp_leaves_the_stream_going_on(stray: float, outcome: str) -> None:
    gate = StampGate(max_gap_s=0.1)
    assert gate.admit(1.000) == gate.admit(1.004) == StampGate.TAKEN
    assert gate.admit(stray) == outcome
    taken = [gate.admit(1.008 + 0.004 * k) for k in range(10)]
    assert taken == [StampGate.TAKEN] * 10
    assert gate.newest_s == pytest.approx(1.044)


@settings(max_examples=200, deadline=None)
@given(period=st.floats(0.001, 0.05), stray=st.floats(0.2, 1e9), at=st.integers(1, 50))
def test_a_single_future_stamp_is_never_taken(period: float, stray: float, at: int) -> None:
    gate = StampGate(max_gap_s=0.1)
    for k in range(60):
        if k == at:
            assert gate.admit(period * at + stray) == StampGate.STAMP_JUMP
        assert gate.admit(period * k) == StampGate.TAKEN
    assert gate.newest_s == pytest.approx(period * 59)


def test_a_stream_that_resumes_after_an_outage_loses_one_sample() -> None:
    gate = StampGate(max_gap_s=0.1)
    assert gate.admit(1.0) == StampGate.TAKEN
    assert gate.admit(4.0) == StampGate.STAMP_JUMP  # the driver restarted 3 s later
    assert [gate.admit(4.0 + 0.004 * k) for k in range(1, 4)] == [StampGate.TAKEN] * 3
