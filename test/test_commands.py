"""Command gates and pacing of the plant (pure: no ROS, no PyBullet)."""

from __future__ import annotations

import math

import pytest
from numpy.testing import assert_allclose

from omni_humanoid_sim.commands import (
    ArmCommandGate,
    Rejection,
    WheelCommandGate,
    check_joint_values,
    check_stamp,
    rejection_values,
)
from omni_humanoid_sim.pacing import Pace, PaceMeter, Pacer, StepSchedule, steps_per_sample

WHEELS = ("wheel_fl", "wheel_rl", "wheel_rr", "wheel_fr")


@pytest.mark.parametrize(
    ("names", "values", "expected"),
    [
        (list(WHEELS), [1.0, 2.0, math.nan, 4.0], Rejection.NON_FINITE),
        (list(WHEELS), [1.0, 2.0, math.inf, 4.0], Rejection.NON_FINITE),
        (["wheel_fl", "wheel_rl", "wheel_rr", "wheel_xx"], [0.0] * 4, Rejection.UNKNOWN_NAME),
        (list(WHEELS), [1.0, 2.0, 3.0], Rejection.LENGTH_MISMATCH),
        ([], [], Rejection.LENGTH_MISMATCH),
        (["wheel_fl", "wheel_fl", "wheel_rr", "wheel_fr"], [0.0] * 4, Rejection.DUPLICATE_NAME),
        (["wheel_fl", "wheel_rl"], [0.0] * 2, Rejection.MISSING_NAME),
    ],
)
def test_bad_wheel_commands_are_rejected_and_change_nothing(
    names: list[str], values: list[float], expected: Rejection
) -> None:
    gate = WheelCommandGate(WHEELS, 0.2)
    assert gate.submit(list(WHEELS), [1.0, 2.0, 3.0, 4.0], 1.0, 1.0) is None
    assert gate.submit(names, values, 1.05, 1.05) is expected
    assert_allclose(gate.rates(1.1), [1.0, 2.0, 3.0, 4.0])
    assert gate.rejected[expected] == 1


def test_wheel_command_in_any_order() -> None:
    gate = WheelCommandGate(WHEELS, 0.2)
    order = ["wheel_fr", "wheel_fl", "wheel_rr", "wheel_rl"]
    assert gate.submit(order, [4.0, 1.0, 3.0, 2.0], 0.0, 2.0) is None
    assert_allclose(gate.rates(2.0), [1.0, 2.0, 3.0, 4.0])


def test_wheel_command_times_out_in_sim_time() -> None:
    gate = WheelCommandGate(WHEELS, 0.2)
    assert gate.timed_out(0.0)
    assert_allclose(gate.rates(0.0), 0.0)
    gate.submit(list(WHEELS), [1.0] * 4, 10.0, 10.0)
    assert_allclose(gate.rates(10.2), 1.0)
    assert not gate.timed_out(10.2)
    assert gate.timed_out(10.201)
    assert_allclose(gate.rates(10.201), 0.0)


@pytest.mark.parametrize(("stamp", "expected"), [
    (0.0, None), (9.81, None), (10.19, None), (9.79, Rejection.STALE), (10.21, Rejection.FUTURE),
])
def test_stamp_window(stamp: float, expected: Rejection | None) -> None:
    assert check_stamp(stamp, 10.0, 0.2) is expected


def test_stale_command_is_not_applied() -> None:
    gate = WheelCommandGate(WHEELS, 0.2)
    assert gate.submit(list(WHEELS), [1.0] * 4, 5.0, 5.5) is Rejection.STALE
    assert gate.timed_out(5.5)


def test_arm_gate_accepts_subsets() -> None:
    gate = ArmCommandGate(("a", "b", "c"), 0.2)
    assert gate.submit(["c"], [0.5], 0.0, 3.0) == {"c": 0.5}
    assert gate.submit(["c", "d"], [0.5, 0.1], 0.0, 3.0) is Rejection.UNKNOWN_NAME
    assert gate.submit(["c"], [math.nan], 0.0, 3.0) is Rejection.NON_FINITE
    assert gate.submit(["c"], [0.1], 1.0, 3.0) is Rejection.STALE
    assert sum(gate.rejected.values()) == 3


def test_check_joint_values_returns_mapping() -> None:
    assert check_joint_values(["b", "a"], [2.0, 1.0], ("a", "b"), require_all=True) == {
        "a": 1.0, "b": 2.0}


def test_steps_per_sample() -> None:
    assert steps_per_sample(500.0, 0.002) == 1
    assert steps_per_sample(250.0, 0.002) == 2
    assert steps_per_sample(100.0, 0.002) == 5
    assert steps_per_sample(5000.0, 0.002) == 1
    with pytest.raises(ValueError):
        steps_per_sample(0.0, 0.002)


def test_pacer_follows_rtf() -> None:
    pacer = Pacer(0.002, 2.0)
    sim = 0.0
    for k in range(1, 1001):
        wall = 0.001 * k
        sim += 0.002 * pacer.steps_due(wall, sim)
    assert sim == pytest.approx(2.0 * 1.0, abs=0.0041)


def test_pacer_gives_up_lost_time_instead_of_bursting() -> None:
    pacer = Pacer(0.002, 1.0, max_steps_per_call=25)
    assert pacer.steps_due(0.0, 0.0) == 0
    assert pacer.steps_due(10.0, 0.0) == 25  # 10 s behind: capped, re-anchored
    assert pacer.steps_due(10.0, 0.05) == 0
    assert pacer.steps_due(10.01, 0.05) == 5


def test_pacer_free_running() -> None:
    pacer = Pacer(0.002, 0.0, max_steps_per_call=10)
    assert pacer.steps_due(0.0, 0.0) == 10 and pacer.wall_time_of(1.0) is None


def test_pacer_says_when_a_sim_time_is_due() -> None:
    pacer = Pacer(0.002, 2.0)
    assert pacer.wall_time_of(0.1) is None  # not anchored yet
    pacer.steps_due(5.0, 1.0)
    assert pacer.wall_time_of(1.1) == pytest.approx(5.05)


def test_step_schedule_outputs_and_lockstep_commands() -> None:
    schedule = StepSchedule(0.002, {"clock": 50.0, "truth": 250.0}, command_rate_hz=250.0)
    assert [schedule.outputs(k) for k in (0, 1, 2, 9, 10)] == [
        ("clock", "truth"), (), ("truth",), (), ("clock", "truth")]
    assert [schedule.command_stamp_ns(k) for k in (0, 1, 2, 3)] == [0, None, 4_000_000, None]
    assert schedule.stamp_ns(7) == 14_000_000


def test_the_plant_wakes_only_for_steps_that_publish_or_wait() -> None:
    # Free-running: the 250 Hz outputs every 2 steps of 2 ms are the only events.
    free = StepSchedule(0.002, {"clock": 50.0, "joints": 250.0, "truth": 250.0})
    assert [free.next_event_step(k) for k in range(6)] == [2, 2, 4, 4, 6, 6]
    # Slower outputs and a faster lockstep command: the command ticks are events too.
    slow = StepSchedule(0.002, {"clock": 50.0, "truth": 100.0}, command_rate_hz=250.0)
    assert [slow.next_event_step(k) for k in (0, 1, 2, 4, 5, 8, 9)] == [2, 2, 4, 5, 6, 10, 10]


def test_rejections_are_counted_per_gate_and_reason_for_the_diagnostics() -> None:
    wheels, arms = WheelCommandGate(WHEELS, 0.2), ArmCommandGate(["left_arm_elbow"], 0.2)
    assert rejection_values(wheels, arms) == {"rejected_commands": "0"}
    wheels.submit(list(WHEELS), [math.nan] * 4, 1.0, 1.0)
    wheels.submit(list(WHEELS), [0.0] * 4, 0.5, 1.0)
    wheels.submit(list(WHEELS), [0.0] * 4, 0.5, 1.0)
    arms.submit(["left_arm_elbow"], [math.inf], 1.0, 1.0)
    assert rejection_values(wheels, arms) == {
        "rejected_commands": "4", "rejected_arm_non_finite": "1",
        "rejected_wheel_non_finite": "1", "rejected_wheel_stale": "2"}


def test_the_pace_is_measured_between_two_reads() -> None:
    meter = PaceMeter(0.002, 1.0, wall_s=100.0)
    assert meter.read(101.0, 475) == Pace(475.0, 475 * 0.002, slow=False)
    assert meter.read(103.0, 1275) == Pace(400.0, 400 * 0.002, slow=True)  # below 0.9 x 1
    assert meter.read(103.0, 1275).steps_per_s == 0.0  # no wall time passed: no steps
    fast = PaceMeter(0.002, 0.0, wall_s=0.0)  # as fast as possible: never slow
    assert fast.read(1.0, 100) == Pace(100.0, 0.2, slow=False)


def test_a_foreign_command_is_rejected_under_its_first_other_reason() -> None:
    """A second publisher's command (stream_gate.PublisherGate) changes nothing; it is
    counted as foreign_publisher only when nothing else is wrong with it."""
    gate = WheelCommandGate(WHEELS, 0.2)
    assert gate.submit(list(WHEELS), [1.0] * 4, 5.0, 5.0) is None
    assert gate.submit(list(WHEELS), [9.0] * 4, 5.001, 5.001,
                       foreign=True) is Rejection.FOREIGN_PUBLISHER
    assert gate.submit(list(WHEELS), [9.0] * 4, 4.0, 5.002, foreign=True) is Rejection.STALE
    assert gate.submit(list(WHEELS), [math.nan] * 4, 5.0, 5.003,
                       foreign=True) is Rejection.NON_FINITE
    assert_allclose(gate.rates(5.1), 1.0)
    assert not gate.timed_out(5.19) and gate.timed_out(5.21)  # its own timeout runs on
