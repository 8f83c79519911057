"""The time-optimal bound of a route (analysis/time_bound.py) and its metrics.

The bound: per segment, the body-frame displacement under the held heading, per axis the
rest-to-rest trapezoid d/v + v/a (triangle 2 sqrt(d/a) below d = v²/a), the slowest axis;
summed over the segments. Issue 14 quotes 17.0 s for four_points with the shipped limits.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import synthetic_bags as syn
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic_bags import write_synthetic_bag

from omni_humanoid_tools.analysis.comparison import compare
from omni_humanoid_tools.analysis.metrics import compute_metrics
from omni_humanoid_tools.analysis.report import analyze, format_metrics
from omni_humanoid_tools.analysis.run_data import RUN_PARAMS_FILE, load_run, run_limits
from omni_humanoid_tools.analysis.time_bound import (
    rest_to_rest_time_s,
    segment_bounds_s,
    time_optimal_bound_s,
)
from omni_humanoid_tools.harness.scenario import load_scenario
from omni_humanoid_tools.harness.stack import (
    node_overrides,
    node_set,
    resolved_params,
    write_params_record,
)

REPO = Path(__file__).resolve().parents[1]


def _shipped_limits() -> tuple[list[float], list[float]]:
    """max_velocity and max_acceleration of config/cascade.yaml's ``/**`` block."""
    block = yaml.safe_load((REPO / "config" / "cascade.yaml").read_text())["/**"]
    params = block["ros__parameters"]
    return params["max_velocity"], params["max_acceleration"]


def test_shipped_limits_are_the_issues() -> None:
    assert _shipped_limits() == ([0.4, 0.4, 1.0], [0.8, 0.8, 2.0])


def test_four_points_bound_is_17_s() -> None:
    scenario = load_scenario(REPO / "config" / "scenarios" / "four_points.yaml")
    x, y, yaw = scenario.initial_pose
    v, a = _shipped_limits()
    # v²/a = 0.2 m: every axis of every segment cruises; t = d/0.4 + 0.5 of the longer axis.
    per_segment = segment_bounds_s((x, y), scenario.goals, yaw, v, a)
    assert per_segment.tolist() == pytest.approx([3.0, 4.25, 4.25, 5.5], abs=1e-12)
    assert time_optimal_bound_s((x, y), scenario.goals, yaw, v, a) == pytest.approx(
        17.0, abs=0.01)


def test_hand_computed_cases() -> None:
    v, a = (0.4, 0.4, 1.0), (0.8, 0.8, 2.0)
    # 0.1 m < v²/a = 0.2 m: a triangle, 2 sqrt(0.1 / 0.8) = 0.7071 s (peak speed 0.283 m/s).
    assert time_optimal_bound_s((0.0, 0.0), [(0.1, 0.0)], 0.0, v, a) == pytest.approx(
        0.70711, abs=1e-5)
    # Exactly v²/a: both profiles give 2 v / a = 1.0 s.
    assert rest_to_rest_time_s([0.2], 0.4, 0.8)[0] == pytest.approx(1.0, abs=1e-12)
    assert time_optimal_bound_s((0.0, 0.0), [(0.2 - 1e-12, 0.0)], 0.0, v, a) == pytest.approx(
        1.0, abs=1e-9)
    # The body frame matters with unequal axes: y at 0.2 m/s, facing +y the world y
    # displacement is body x (1/0.4 + 0.5 = 3.0 s); facing +x it is body y (1/0.2 + 0.25).
    slow_y = (0.4, 0.2, 1.0)
    assert time_optimal_bound_s((0.0, 0.0), [(0.0, 1.0)], math.pi / 2, slow_y, a) == \
        pytest.approx(3.0, abs=1e-12)
    assert time_optimal_bound_s((0.0, 0.0), [(0.0, 1.0)], 0.0, slow_y, a) == \
        pytest.approx(5.25, abs=1e-12)
    # At 45° a 1 m world x displacement is 0.7071 m on each body axis: 0.7071/0.4 + 0.5.
    assert time_optimal_bound_s((0.0, 0.0), [(1.0, 0.0)], math.pi / 4, v, a) == \
        pytest.approx(math.sqrt(0.5) / 0.4 + 0.5, abs=1e-12)
    # A start away from the origin, and a back-and-forth route: 2 x (1/0.4 + 0.5).
    assert time_optimal_bound_s((1.0, 1.0), [(2.0, 1.0), (1.0, 1.0)], 0.0, v, a) == \
        pytest.approx(6.0, abs=1e-12)
    assert time_optimal_bound_s((0.0, 0.0), [], 0.0, v, a) == 0.0
    with pytest.raises(ValueError, match="positive"):
        rest_to_rest_time_s([1.0], 0.0, 0.8)


_distance = st.floats(0.0, 20.0, allow_nan=False)
_limit = st.floats(0.01, 10.0, allow_nan=False)
_coordinate = st.floats(-10.0, 10.0, allow_nan=False)
_route = st.lists(st.tuples(_coordinate, _coordinate), min_size=1, max_size=6)


@given(_distance, _limit, _limit, st.sampled_from([1.0, -1.0]))
def test_single_axis_segment_is_the_trapezoid_formula(d: float, v: float, a: float,
                                                      sign: float) -> None:
    want = d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)
    # Along body x (heading 0), along body y (heading 0), and along body x facing -y.
    assert time_optimal_bound_s((0.0, 0.0), [(sign * d, 0.0)], 0.0, (v, 1.0, 1.0),
                                (a, 1.0, 1.0)) == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert time_optimal_bound_s((0.0, 0.0), [(0.0, sign * d)], 0.0, (1.0, v, 1.0),
                                (1.0, a, 1.0)) == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert time_optimal_bound_s((0.0, 0.0), [(0.0, sign * d)], -math.pi / 2, (v, 1.0, 1.0),
                                (a, 1.0, 1.0)) == pytest.approx(want, rel=1e-9, abs=1e-9)


@settings(max_examples=200)
@given(_route, _coordinate, _limit, _limit, _limit, _limit, st.integers(0, 3),
       st.floats(0.05, 1.0))
def test_a_smaller_limit_never_gives_a_smaller_bound(
    route: list[tuple[float, float]], heading: float, vx: float, vy: float, ax: float,
    ay: float, which: int, factor: float,
) -> None:
    limits = [vx, vy, ax, ay]
    tighter = list(limits)
    tighter[which] *= factor
    bound = time_optimal_bound_s((0.0, 0.0), route, heading, limits[:2], limits[2:])
    assert time_optimal_bound_s((0.0, 0.0), route, heading, tighter[:2], tighter[2:]) >= \
        bound * (1 - 1e-12)
    # And it is at least each axis' distance at full speed, and at full acceleration.
    body = np.diff(np.vstack([(0.0, 0.0), route]), axis=0) @ np.array(
        [[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
    for axis, (v, a) in enumerate(((vx, ax), (vy, ay))):
        d = np.abs(body[:, axis])
        assert bound >= float(np.max(d / v)) * (1 - 1e-9)
        assert bound >= float(np.max(2 * np.sqrt(d / a))) * (1 - 1e-9)


# ----------------------------------------------------------------- the metrics of a run


@pytest.fixture(scope="module")
def synthetic_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag_dir = tmp_path_factory.mktemp("bound") / "cascade_run"
    write_synthetic_bag(bag_dir, controller="cascade")
    return bag_dir


def _run_copy(bag: Path, tmp_path: Path, params: dict[str, Any] | None) -> Path:
    run_dir = tmp_path / bag.name
    shutil.copytree(bag, run_dir)
    if params is not None:
        (run_dir / RUN_PARAMS_FILE).write_text(yaml.safe_dump(params))
    return run_dir


def test_synthetic_run_bound_and_ratio(synthetic_run: Path) -> None:
    """(0, 0) -> (1, 0) -> (1, 1) facing +x, shipped limits: 3.0 s + 3.0 s."""
    metrics = analyze(synthetic_run)
    total = syn.REACH_TAU[1] * syn.T_SEG_S + syn.T_SEG_S  # 19.6 s
    assert metrics["total_time_s"] == pytest.approx(total, abs=1e-9)
    assert metrics["time_optimal_bound_s"] == pytest.approx(6.0, abs=1e-9)
    assert metrics["time_ratio"] == pytest.approx(total / 6.0, abs=1e-9)  # 3.2667
    assert metrics["bound_limits_source"] == "config/cascade.yaml"
    assert metrics["bound_max_velocity"] == [0.4, 0.4, 1.0]
    assert metrics["bound_max_acceleration"] == [0.8, 0.8, 2.0]
    text = format_metrics(metrics)
    assert "time-optimal bound 6.00 s (limits from config/cascade.yaml), time / bound 3.27" \
        in text


def test_the_runs_recorded_limits_are_used(synthetic_run: Path, tmp_path: Path) -> None:
    """params.yaml: the cascade's loops, smallest per axis; not another controller's."""
    run_dir = _run_copy(synthetic_run, tmp_path, {
        "/**": {"ros__parameters": {"max_velocity": [0.4, 0.4, 1.0],
                                    "max_acceleration": [0.8, 0.8, 2.0]}},
        "position_loop": {"ros__parameters": {"max_velocity": [0.2, 0.4, 1.0]}},
        "velocity_loop": {"ros__parameters": {"max_acceleration": [0.8, 0.4, 2.0]}},
        "pid_baseline": {"ros__parameters": {"max_velocity": [0.01, 0.01, 0.01]}},
    })
    metrics = compute_metrics(load_run(run_dir))
    assert metrics["bound_limits_source"] == "params.yaml"
    assert metrics["bound_max_velocity"] == [0.2, 0.4, 1.0]
    assert metrics["bound_max_acceleration"] == [0.8, 0.4, 2.0]
    # (1, 0) on x: 1/0.2 + 0.2/0.8 = 5.25 s; (0, 1) on y: 1/0.4 + 0.4/0.4 = 3.5 s.
    assert metrics["time_optimal_bound_s"] == pytest.approx(8.75, abs=1e-9)
    assert metrics["time_ratio"] == pytest.approx(19.6 / 8.75, abs=1e-9)  # 2.24
    limits, source = run_limits(run_dir, "pid")  # the baseline's own limits
    assert source == "params.yaml" and limits is not None
    assert limits.max_velocity == (0.01, 0.01, 0.01)
    # A bare .mcap: the run directory is its folder.
    (mcap,) = run_dir.glob("*.mcap")
    assert load_run(mcap).limits_source == "params.yaml"


def test_a_record_without_limits_falls_back_to_the_defaults(synthetic_run: Path,
                                                            tmp_path: Path) -> None:
    run_dir = _run_copy(synthetic_run, tmp_path, {"plant": {"ros__parameters": {"rtf": 1.0}}})
    limits, source = run_limits(run_dir, "cascade")
    assert source == "config/cascade.yaml" and limits is not None
    assert limits.max_velocity == (0.4, 0.4, 1.0)
    (run_dir / RUN_PARAMS_FILE).write_text("{not: yaml: at all")
    assert run_limits(run_dir, "cascade")[1] == "config/cascade.yaml"


def test_no_goal_reached_gives_no_bound(synthetic_run: Path) -> None:
    run = load_run(synthetic_run)
    run.events = [e for e in run.events if e.kind != "reached"]
    metrics = compute_metrics(run)
    assert metrics["total_time_s"] is None
    assert metrics["time_optimal_bound_s"] is None and metrics["time_ratio"] is None


def test_compare_shows_bound_and_ratio(synthetic_run: Path, tmp_path: Path) -> None:
    slow = _run_copy(synthetic_run, tmp_path, {"/**": {"ros__parameters": {
        "max_velocity": [0.2, 0.2, 1.0], "max_acceleration": [0.8, 0.8, 2.0]}}})
    rows = dict(compare([synthetic_run, slow]).rows)
    # At 0.2 m/s each 1 m segment takes 1/0.2 + 0.2/0.8 = 5.25 s.
    assert rows["time-optimal bound [s]"] == ["6.00", "10.50"]
    assert rows["time / bound"] == ["3.27", "1.87"]


def test_the_harness_records_what_it_gives_the_nodes(tmp_path: Path) -> None:
    """A scenario's override reaches params.yaml, and analyze reads it back."""
    scenario = load_scenario(REPO / "config" / "scenarios" / "four_points.yaml")
    scenario.params["velocity_loop"] = {"max_acceleration": [0.5, 0.6, 2.0]}
    overrides = node_overrides(scenario, tmp_path / "bag", 1.0, lockstep=True)
    nodes = ["recorder", *node_set("cascade")]
    resolved = resolved_params(nodes, overrides)
    assert resolved["position_loop"]["max_acceleration"] == [0.8, 0.8, 2.0]  # cascade.yaml
    assert resolved["velocity_loop"]["max_acceleration"] == [0.5, 0.6, 2.0]  # the scenario
    assert resolved["position_loop"]["horizon_s"] == 0.8  # its own block
    assert resolved["plant"]["initial_pose"] == [0.0, 0.0, 0.0]  # the run's overrides
    assert resolved["recorder"]["output"] == str(tmp_path / "bag")
    write_params_record(tmp_path / RUN_PARAMS_FILE, nodes, overrides)
    limits, source = run_limits(tmp_path, "cascade")
    assert source == "params.yaml" and limits is not None
    assert limits.max_velocity == (0.4, 0.4, 1.0)
    assert limits.max_acceleration == (0.5, 0.6, 2.0)


def test_noise_free_encoders_are_not_compensated_for_missed_pulses(tmp_path: Path) -> None:
    # A sweep --params file may ask the observer to compensate the default noise's
    # missed pulses; a noise-free scenario's encoders miss none, so the harness says 0.
    scenario = load_scenario(REPO / "config" / "scenarios" / "four_points.yaml")
    scenario.params["fusion_observer"] = {"encoder_missed_pulse_probability": 0.001}
    noisy = node_overrides(scenario, tmp_path / "bag", 1.0)
    assert noisy["fusion_observer"]["encoder_missed_pulse_probability"] == 0.001
    clean = dataclasses.replace(scenario, sensor_noise="none")
    overrides = node_overrides(clean, tmp_path / "bag", 1.0)
    assert overrides["encoders"]["noise_free"] is True
    assert overrides["fusion_observer"]["encoder_missed_pulse_probability"] == 0.0
