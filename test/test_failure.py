"""How a run failed (analysis/failure.py) and ``compare --markdown``, on synthetic bags.

The bags are test/synthetic_bags.py's run (two goals, both reached, true final errors 6.2 and
4.0 mm), rewritten into the failures to recognise: a goal never announced (timeout), a
robot frozen at the start (never moved), a path blown up out of the workspace or a speed
ten times the real one (diverged), and a tolerance below the true error (false reach).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import synthetic_bags as syn
from rclpy.serialization import deserialize_message, serialize_message
from synthetic_bags import write_synthetic_bag

from omni_humanoid_core.goals import Workspace
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.topics import KNOWN_TOPICS, message_class
from omni_humanoid_tools.analysis.comparison import MARKDOWN_COLUMNS, ComparisonTable, compare
from omni_humanoid_tools.analysis.failure import (
    NEVER_MOVED_MPS,
    RunEnvelope,
    classify_failure,
    false_reaches,
)
from omni_humanoid_tools.bag.metadata import qos_profiles_yaml
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.bag.recorder_qos import qos_spec
from omni_humanoid_tools.bag.writer import BagWriter
from omni_humanoid_tools.harness import cli

ODOMETRY = message_class("nav_msgs/msg/Odometry")
#: The synthetic run's two true final errors (m), from its closed forms.
FINAL_ERRORS_M = tuple(
    math.hypot((1 - math.cos(math.pi * (1 - tau))) / 2, abs(a) * math.sin(math.pi * tau) ** 2)
    for tau, a in zip(syn.REACH_TAU, (0.02, -0.03), strict=True))


def rewrite_bag(src: Path, dst: Path, *, drop: Callable[[str, int], bool] = lambda t, k: False,
                truth: Callable[[Any], None] | None = None) -> Path:
    """Copy a bag, leaving out the k-th message of a topic where ``drop(topic, k)`` and
    changing each /sim/ground_truth message in place with ``truth``."""
    table = {topic.name: topic for topic in KNOWN_TOPICS}
    with BagReader(src) as bag:
        topics, custom = bag.topics(), bag.metadata().custom_data
        records = list(bag.raw_messages())
    counts: dict[str, int] = {}
    with BagWriter(dst, custom_data=custom) as out:
        for name in sorted(topics):
            out.add_topic(name, topics[name],
                          qos_profiles_yaml([qos_spec(profile_for(table[name].qos))]))
        for topic, log_ns, data in records:
            k = counts.get(topic, 0)
            counts[topic] = k + 1
            if drop(topic, k):
                continue
            if topic == "/sim/ground_truth" and truth is not None:
                msg = deserialize_message(data, ODOMETRY)
                truth(msg)
                data = serialize_message(msg)
            out.write(topic, data, log_ns)
    return dst


def _last_reach(topic: str, k: int) -> bool:
    return topic == "/goal_reached" and k == 1


def _every_reach(topic: str, _k: int) -> bool:
    return topic == "/goal_reached"


def _frozen(msg: Any) -> None:
    msg.pose.pose.position.x = msg.pose.pose.position.y = 0.0
    msg.twist.twist.linear.x = msg.twist.twist.linear.y = 0.0


def _blown_up(msg: Any) -> None:
    msg.pose.pose.position.x *= 12.0


def _ten_times_faster(msg: Any) -> None:
    msg.twist.twist.linear.x *= 10.0
    msg.twist.twist.linear.y *= 10.0


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("failures")
    base = root / "ok"
    write_synthetic_bag(base, controller="cascade")
    runs = {
        "ok": base,
        "timeout": rewrite_bag(base, root / "timeout", drop=_last_reach),
        "never_moved": rewrite_bag(base, root / "never_moved", drop=_every_reach,
                                   truth=_frozen),
        "left_workspace": rewrite_bag(base, root / "left_workspace", drop=_last_reach,
                                      truth=_blown_up),
        "too_fast": rewrite_bag(base, root / "too_fast", drop=_last_reach,
                                truth=_ten_times_faster),
        "bare": rewrite_bag(base, root / "bare", drop=lambda t, k: t in (
            "/goal_reached", "/observer/odom", "/wheel_cmd")),
        "false_reach": rewrite_bag(base, root / "false_reach"),
    }
    # The harness's record of the run's parameters: a tolerance below goal 1's true error.
    (runs["false_reach"] / "params.yaml").write_text(
        "position_loop:\n  ros__parameters:\n    goal_tolerance_m: 0.005\n")
    return runs


@pytest.fixture(scope="module")
def table(bags: dict[str, Path]) -> ComparisonTable:
    return compare(list(bags.values()))


@pytest.fixture(scope="module")
def failures(bags: dict[str, Path], table: ComparisonTable) -> dict[str, str | None]:
    return dict(zip(bags, table.failures, strict=True))


def test_a_run_that_reached_every_goal_within_the_tolerance_did_not_fail(
        failures: dict[str, str | None]) -> None:
    assert failures["ok"] is None


def test_timeout(failures: dict[str, str | None]) -> None:
    assert failures["timeout"] == "timeout: 1/2 reached"


def test_never_moved(failures: dict[str, str | None]) -> None:
    assert failures["never_moved"] == "never moved (peak speed 0.0 mm/s)"


def test_diverged(failures: dict[str, str | None]) -> None:
    # Goal 1 was announced with the true x twelve times what it was: a false reach too.
    x1 = (1 - math.cos(math.pi * syn.REACH_TAU[0])) / 2
    y1 = 0.02 * math.sin(math.pi * syn.REACH_TAU[0]) ** 2
    assert failures["left_workspace"] == (
        "diverged: left the workspace (ground truth spans x 0.00 to 12.00 m, y 0.00 to "
        "1.00 m); false reach: goal 1 announced with a true error of "
        f"{math.hypot(12 * x1 - 1, y1) * 1e3:.1f} mm")
    assert "10926.1 mm" in str(failures["left_workspace"])
    # 10 x the synthetic peak of pi/20 m/s against 1.5 x hypot(0.4, 0.4) of config/cascade.yaml.
    assert failures["too_fast"] == ("diverged: peak speed 1.57 m/s above 1.5 x the 0.57 m/s "
                                    "limit")


def test_false_reach_counts_even_when_every_goal_was_announced(
        failures: dict[str, str | None]) -> None:
    assert FINAL_ERRORS_M[0] > 0.005 > FINAL_ERRORS_M[1]
    assert failures["false_reach"] == (
        f"false reach: goal 1 announced with a true error of {FINAL_ERRORS_M[0] * 1e3:.1f} mm")
    assert failures["false_reach"] == (
        "false reach: goal 1 announced with a true error of 6.2 mm")


def test_markdown_has_one_row_per_run_and_dashes_for_missing_values(
        bags: dict[str, Path], table: ComparisonTable) -> None:
    lines = table.markdown().splitlines()
    assert len(lines) == 2 + len(bags)
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == ["run", "goals reached", *(c[0] for c in MARKDOWN_COLUMNS), "failure"]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    assert all(len(row) == len(header) for row in rows)
    by_bag = {name: dict(zip(header, row, strict=True)) for name, row in zip(bags, rows,
                                                                             strict=True)}
    ok, bare, false = by_bag["ok"], by_bag["bare"], by_bag["false_reach"]
    assert [row["failure"] for row in by_bag.values()] == [
        f or "none" for f in table.failures]
    rms = table.metrics[0]["rms_deviation_m"]
    assert ok == {
        "run": "cascade (ok)", "goals reached": "2/2",
        "worst true final error [mm]": f"{max(FINAL_ERRORS_M) * 1e3:.1f}",
        "max cross-track [mm]": "30.0", "RMS cross-track [mm]": f"{rms * 1e3:.1f}",
        "max heading deviation [deg]":
            f"{math.degrees(table.metrics[0]['max_heading_deviation_rad']):.2f}",
        "route time [s]": "19.60", "peak wheel command [rad/s]": "7.50",
        "observer RMS position error [mm]": f"{math.hypot(2.0, 3.0):.1f}", "failure": "none",
    }
    assert ok["worst true final error [mm]"] == "6.2"
    assert bare["goals reached"] == "0/2" and bare["failure"] == "timeout: 0/2 reached"
    for key in ("worst true final error [mm]", "route time [s]",
                "peak wheel command [rad/s]", "observer RMS position error [mm]"):
        assert bare[key] == "-", key
    # Goal 1 stays the active goal while the robot drives on to (1, 1): 1 m off its line.
    assert bare["max cross-track [mm]"] == "1000.0"
    assert false["failure"].startswith("false reach: goal 1 ")


def test_cli_compare_markdown(bags: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["compare", "--markdown", str(bags["timeout"])]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| run | goals reached | worst true final error [mm] |")
    assert out[1].startswith("| --- | ---: |")
    assert out[2].startswith("| cascade | 1/2 | 6.2 | 30.0 |")
    assert out[2].endswith("| timeout: 1/2 reached |") and len(out) == 3


# ------------------------------------------------------------------- the rules alone

ENVELOPE = RunEnvelope(0.01, Workspace(-10.0, 10.0, -10.0, 10.0), math.hypot(0.4, 0.4),
                       (-1.0, 2.0, -0.5, 1.5))


def _metrics(*reached: bool, errors: tuple[float | None, ...] = (), peak: float | None = 0.4,
             cancelled: tuple[bool, ...] = ()) -> dict[str, Any]:
    goals = [{"index": i + 1, "reached": r,
              "cancelled": cancelled[i] if i < len(cancelled) else False,
              "final_error_m": errors[i] if i < len(errors) else 0.004}
             for i, r in enumerate(reached)]
    return {"goals": goals, "peak_speed_mps": peak}


def test_rules_in_order() -> None:
    assert classify_failure(_metrics(True, True), ENVELOPE) is None
    assert classify_failure({}, ENVELOPE) == "no goal was sent"
    assert classify_failure(_metrics(True, False, False), ENVELOPE) == "timeout: 1/3 reached"
    assert classify_failure(_metrics(False, peak=NEVER_MOVED_MPS * 0.5), ENVELOPE) == (
        "never moved (peak speed 25.0 mm/s)")
    outside = RunEnvelope(0.01, Workspace(-1.0, 1.0, -1.0, 1.0), 0.566, (-1.0, 2.0, 0.0, 0.5))
    # Diverged comes first: a robot thrown out of the workspace at low speed diverged.
    assert classify_failure(_metrics(False, peak=0.01), outside).startswith(
        "diverged: left the workspace")
    assert classify_failure(_metrics(False, peak=0.9), ENVELOPE) == (
        "diverged: peak speed 0.90 m/s above 1.5 x the 0.57 m/s limit")
    assert classify_failure(_metrics(False, peak=0.84), ENVELOPE) == "timeout: 0/1 reached"
    nan = RunEnvelope(0.01, None, None, (math.nan, 1.0, 0.0, 1.0))
    assert classify_failure(_metrics(False), nan) == "diverged: non-finite ground truth"
    assert classify_failure(_metrics(False, peak=math.inf), ENVELOPE) == (
        "diverged: non-finite ground-truth speed")


def test_cancelled_goals_are_not_failures_and_false_reaches_add_up() -> None:
    assert classify_failure(_metrics(False, True, cancelled=(True,)), ENVELOPE) is None
    both = _metrics(True, True, False, errors=(0.012, 0.0101, None))
    assert classify_failure(both, ENVELOPE) == (
        "timeout: 2/3 reached; false reach: goal 1 announced with a true error of 12.0 mm; "
        "goal 2 announced with a true error of 10.1 mm")
    assert false_reaches(both, 0.011) == [(1, 0.012)]
    assert false_reaches(both, None) == []  # no tolerance known: nothing to call false
    unknown = RunEnvelope(None, None, None, (0.0, 0.0, 0.0, 0.0))
    assert classify_failure(_metrics(True, errors=(0.5,)), unknown) is None
    assert classify_failure(_metrics(False, peak=None), unknown) == "timeout: 0/1 reached"


def test_runs_of_one_controller_are_labelled_by_their_scenarios() -> None:
    from types import SimpleNamespace

    from omni_humanoid_tools.analysis.comparison import _labels

    def run(controller: str, name: str, scenario: str) -> Any:
        return SimpleNamespace(controller=controller, name=name, scenario=scenario)

    assert _labels([run("cascade", "a_1", "ablation_00"), run("cascade", "a_2", "ablation_01"),
                    run("pid", "p", "four_points")]) == [
        "cascade ablation_00", "cascade ablation_01", "pid"]
    # The same scenario twice (or none recorded): the bag names tell them apart.
    assert _labels([run("cascade", "a_1", "s"), run("cascade", "a_2", "s")]) == [
        "cascade (a_1)", "cascade (a_2)"]
