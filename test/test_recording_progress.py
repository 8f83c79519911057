"""The recorder's progress and the plant's window past it (core.recording_progress,
sim.lockstep_gate.RecorderGate): what counts, and the bound on what a stalled recorder
has not taken (docs/lockstep.md#nothing-lost)."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import pytest
import yaml

from omni_humanoid_core.param_schema import ParameterError
from omni_humanoid_core.recording_progress import (
    LOCKSTEP_HISTORY_DEPTH,
    RecordingProgress,
    max_window_s,
)
from omni_humanoid_ros import topics
from omni_humanoid_sim.config import PlantNodeConfig
from omni_humanoid_sim.lockstep_gate import GateState, RecorderGate
from omni_humanoid_tools.harness.scenario import parse_scenario
from omni_humanoid_tools.harness.stack import node_overrides

MS = 1_000_000
#: The recorded topics at the default rates (Hz) of a cascade run, as the golden bags hold
#: them (test/golden/lockstep_metrics.json: 6001, 1201 and 241 messages in 24 s).
RATES_HZ = {t.name: 250.0 for t in (
    topics.GROUND_TRUTH, topics.SIM_JOINT_STATES, topics.ENCODERS, topics.IMU,
    topics.OBSERVER_ODOM, topics.OBSERVER_ACCEL, topics.ODOM, topics.ACCEL_CMD,
    topics.WHEEL_CMD)} | {t.name: 50.0 for t in (
        topics.CLOCK, topics.VELOCITY_REF, topics.ACCEL_REF)} | {t.name: 10.0 for t in (
            topics.WHEEL_RATE_REF, topics.PREDICTED_POSE, topics.JOINT_STATES)}


def test_the_tick_streams_are_the_recorded_streams_with_a_rate() -> None:
    assert set(RATES_HZ) == {t.name for t in topics.TICK_STREAMS}
    assert set(topics.TICK_STREAMS) < set(topics.ALL_TOPICS)
    assert topics.RECORDER_PROGRESS not in topics.ALL_TOPICS  # never recorded


def test_a_stream_counts_once_it_has_a_publisher_or_a_message() -> None:
    progress = RecordingProgress(["/a", "/b"])
    assert progress.progress_ns() is None
    progress.matched({"/a": 1, "/b": 0})
    assert progress.progress_ns() == 0  # /a: nothing taken, and every stamp is >= 0
    progress.take("/a", 0)
    assert progress.progress_ns() == 1  # through its one stamp
    progress.take("/a", 4 * MS)
    assert progress.progress_ns() == 8 * MS  # its next is a period on
    progress.take("/b", 0)  # /b without a matched publisher, but taken: it counts now
    assert progress.progress_ns() == 1
    progress.matched({"/a": 0, "/b": 0})
    assert progress.progress_ns() == 1  # a lost publisher does not release its stream
    progress.take("/c", 0)
    progress.matched({"/c": 3})
    assert progress.progress_ns() == 1  # not a counted stream


def test_caught_up_progress_reaches_the_plant_whatever_the_rates() -> None:
    """Every stream taken up to the plant's time T: the progress is past T (the slowest,
    10 Hz, does not hold it back a period), so the plant never waits on an idle recorder."""
    progress = RecordingProgress(list(RATES_HZ))
    plant_ns = 996 * MS
    for name, rate in RATES_HZ.items():
        period = round(1e9 / rate)
        for stamp in range(0, plant_ns + 1, period):
            progress.take(name, stamp)
    assert progress.progress_ns() == 1000 * MS


def test_a_stray_stamp_moves_its_stream_only_until_the_next_regular_one() -> None:
    """A foreign sample (docs/faults.md) in the past holds the progress back; one in the
    future moves its own stream only, and the minimum stays with the other streams."""
    progress = RecordingProgress(["/imu", "/encoders"])
    for stamp in (0, 4 * MS, 8 * MS):
        progress.take("/imu", stamp)
        progress.take("/encoders", stamp)
    assert progress.progress_ns() == 12 * MS
    progress.take("/imu", 2 * MS)  # in the past
    assert progress.progress_ns() == 6 * MS
    progress.take("/imu", 12 * MS)
    progress.take("/imu", 500 * MS)  # far in the future
    assert progress.progress_ns() == 12 * MS  # /encoders: taken through 8 ms, next at 12
    progress.take("/encoders", 12 * MS)
    progress.take("/imu", 16 * MS)  # the regular stream again
    progress.take("/imu", 18 * MS)  # 2 ms after one: the period is 2 ms from now on
    progress.take("/encoders", 16 * MS)
    assert progress.progress_ns() == 20 * MS
    progress.take("/imu", 20 * MS)
    assert progress.progress_ns() == 20 * MS  # /encoders: next at 20; /imu: at 22


@pytest.mark.parametrize("stall_ms", [0, 100, 1234])
def test_a_stalled_recorder_leaves_fewer_untaken_than_the_history_depth(stall_ms: int) -> None:
    """The plant steps 2 ms at a time while its gate is open and publishes every stream at
    its rate; the chain answers at once; the recorder takes everything until it stalls at
    ``stall_ms`` and then nothing. The plant stops 0.2 s past the last progress, and no
    stream has more than W f + 1 = 51 messages the recorder has not taken."""
    gate = RecorderGate(window_s=0.2, timeout_s=5.0)
    progress = RecordingProgress(list(RATES_HZ))
    progress.matched(dict.fromkeys(RATES_HZ, 1))
    periods = {name: round(1e9 / rate) for name, rate in RATES_HZ.items()}
    untaken: Counter[str] = Counter()
    stamp = 0
    for _ in range(5000):
        for name, period in periods.items():
            if stamp % period == 0:
                if stamp <= stall_ms * MS:
                    progress.take(name, stamp)
                else:
                    untaken[name] += 1
        if stamp <= stall_ms * MS:
            gate.progress(progress.progress_ns() or 0)
        if gate.check(stamp + 2 * MS, now_s=0.0) is not GateState.OPEN:
            break
        stamp += 2 * MS
    else:
        pytest.fail("the plant never waited for the stalled recorder")
    assert stamp <= gate.limit_ns() < stamp + 2 * MS  # the last progress plus the window
    assert gate.limit_ns() == (progress.progress_ns() or 0) + 200 * MS
    assert 50 <= max(untaken.values()) <= 0.2 * 250 + 1  # W f + 1 at 250 Hz
    assert untaken[topics.JOINT_STATES.name] <= 0.2 * 10 + 1
    assert max(untaken.values()) < LOCKSTEP_HISTORY_DEPTH


def test_the_recorder_gate_waits_then_gives_up_naming_the_recorder() -> None:
    gate = RecorderGate(window_s=0.2, timeout_s=5.0)
    assert gate.check(200 * MS, now_s=0.0) is GateState.OPEN  # 0 + the window
    assert gate.check(202 * MS, now_s=1.0) is GateState.WAITING
    assert gate.waiting_for_ns == 202 * MS and gate.deadline_s() == 6.0 and gate.waits == 1
    gate.progress(2 * MS)
    assert gate.check(202 * MS, now_s=3.0) is GateState.OPEN and gate.deadline_s() is None
    assert gate.waited_s(now_s=10.0) == pytest.approx(2.0)
    assert gate.check(206 * MS, now_s=10.0) is GateState.WAITING
    assert gate.waited_s(now_s=11.0) == pytest.approx(3.0)  # the current wait included
    gate.progress(4 * MS)  # it moved, not far enough: the timeout starts over
    assert gate.check(206 * MS, now_s=14.0) is GateState.WAITING and gate.deadline_s() == 19.0
    assert gate.check(206 * MS, now_s=18.9) is GateState.WAITING
    assert gate.check(206 * MS, now_s=19.0) is GateState.STALLED and gate.waits == 2
    assert gate.fault == (
        "lockstep: no /recorder/progress past 0.004 s after 5.0 s (wall); the recorder has "
        "not taken the messages the plant would step to 0.206 s with; ending the run")


@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_a_bad_window_or_timeout_is_refused(value: float) -> None:
    with pytest.raises(ValueError, match="window_s"):
        RecorderGate(window_s=value, timeout_s=1.0)
    with pytest.raises(ValueError, match="timeout_s"):
        RecorderGate(window_s=0.2, timeout_s=value)
    with pytest.raises(ValueError, match="rate_hz"):
        max_window_s(value)


def test_the_plant_refuses_a_window_its_fastest_stream_would_overflow() -> None:
    assert max_window_s(250.0) == pytest.approx(0.396)
    PlantNodeConfig(lockstep_wait_for_recorder=True, lockstep_recorder_window_s=0.396)
    with pytest.raises(ParameterError, match=r"lockstep_recorder_window_s 0.3 s would let a "
                       r"500 Hz stream .* at most 0.198 s"):
        PlantNodeConfig(lockstep_wait_for_recorder=True, lockstep_recorder_window_s=0.3,
                        ground_truth_rate_hz=500.0)
    PlantNodeConfig(lockstep_recorder_window_s=0.3, ground_truth_rate_hz=500.0)  # not used


def test_the_harness_makes_the_plant_wait_for_its_recorder_in_lockstep() -> None:
    four_points = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "four_points.yaml"
    scenario = parse_scenario(yaml.safe_load(four_points.read_text()))
    assert node_overrides(scenario, Path("bag"), 0.0, lockstep=True)["plant"][
        "lockstep_wait_for_recorder"] is True
    assert "lockstep_wait_for_recorder" not in node_overrides(scenario, Path("bag"), 1.0)["plant"]
