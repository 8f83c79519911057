"""config/ablation/*.yaml: from Table 1 as printed to the shipped defaults, one change a file.

docs/ablation.md is made from runs of these files, so they must stay what it says: the
same route and seed as four_points, 00 the paper's literal values, each later file one
named change on top of the one before, and the last one every shipped default.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from omni_humanoid_control.config import (
    AccelerationLoopConfig,
    FusionObserverConfig,
    PositionLoopConfig,
    VelocityLoopConfig,
)
from omni_humanoid_core.param_schema import NodeConfig, ParameterError
from omni_humanoid_tools.harness.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted((ROOT / "config" / "ablation").glob("*.yaml"))
CONFIGS: dict[str, type[NodeConfig]] = {
    "position_loop": PositionLoopConfig, "velocity_loop": VelocityLoopConfig,
    "acceleration_loop": AccelerationLoopConfig, "fusion_observer": FusionObserverConfig,
}
#: Table 1 as printed (docs/ablation.md, row 00).
LITERAL = {
    "position_loop": {"kinematics_mode": "paper", "feedback_form": "printed",
                      "horizon_s": 0.1, "limit_mode": "none", "decel_fraction": 0.0,
                      "cross_track_horizon_s": 0.0, "convergence_floor": False},
    "velocity_loop": {"kinematics_mode": "paper", "feedback_form": "printed",
                      "horizon_s": 0.02, "limit_mode": "none"},
    "acceleration_loop": {"kinematics_mode": "paper", "limit_mode": "none", "accel_gain": 1.0,
                          "yaw_acceleration_feedback": "measured"},
    "fusion_observer": {"kinematics_mode": "paper", "fusion_mode": "paper",
                        "gyro_bias_time_constant_s": 0.0, "encoder_rate_stride": 1,
                        "odometry_lag_compensation": False,
                        "encoder_missed_pulse_probability": 0.0,
                        "odometry_roller_phase": False},
}


def _scenarios() -> list[Scenario]:
    return [load_scenario(path) for path in FILES]


def _changed(before: dict[str, dict[str, Any]], after: dict[str, dict[str, Any]]
             ) -> set[tuple[str, str]]:
    return {(node, key) for node in after for key in after[node]
            if before.get(node, {}).get(key) != after[node][key]}


def test_files_are_numbered_and_share_the_route_and_seed() -> None:
    four_points = load_scenario(ROOT / "config" / "scenarios" / "four_points.yaml")
    assert [p.name[:3] for p in FILES] == [f"{i:02d}_" for i in range(len(FILES))]
    assert len(FILES) >= 10
    for scenario in _scenarios():
        assert scenario.goals == four_points.goals
        assert scenario.seed == four_points.seed
        assert scenario.tolerance == four_points.tolerance
        assert scenario.controller == "cascade"
        assert set(scenario.params) <= set(CONFIGS)


def test_the_first_file_is_the_paper_as_printed() -> None:
    literal = _scenarios()[0].params
    for node, values in LITERAL.items():
        for key, value in values.items():
            assert literal[node][key] == value, (node, key)


@pytest.mark.parametrize("index", range(1, len(FILES)))
def test_each_file_adds_one_change(index: int) -> None:
    before, after = _scenarios()[index - 1].params, _scenarios()[index].params
    changed = _changed(before, after)
    assert changed, FILES[index].name
    # One change: one parameter name, set the same way in every node that has it.
    assert len({key for _, key in changed}) <= 2, changed
    assert not _changed(after, before) - changed  # nothing removed


def test_the_last_file_is_the_shipped_defaults() -> None:
    last = _scenarios()[-1].params
    for node, config in CONFIGS.items():
        defaults = {spec.name: spec.default for spec in config.specs()}
        for key, value in last.get(node, {}).items():
            assert value == defaults[key], (node, key)
    # Every parameter some file changes is back at its default in the last one.
    changed = {(node, key) for scenario in _scenarios() for node in scenario.params
               for key in scenario.params[node]}
    assert all(key in last[node] for node, key in changed)


@pytest.mark.parametrize(("config", "values", "message"), [
    (PositionLoopConfig, {"limit_mode": "soft"}, "limit_mode must be 'scale' or 'clip' or 'none'"),
    (VelocityLoopConfig, {"feedback_form": "lagrange"}, "feedback_form must be"),
    (PositionLoopConfig, {"convergence_floor": False}, "needs convergence_eps_rel > 0"),
    (AccelerationLoopConfig, {"yaw_acceleration_feedback": "zero"}, "yaw_acceleration_feedback"),
])
def test_a_bad_departure_value_is_refused_at_start_up(
        config: type[NodeConfig], values: dict[str, Any], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        config.from_params(values)


def test_the_literal_values_are_accepted() -> None:
    for node, config in CONFIGS.items():
        config.from_params(_scenarios()[0].params[node])


@pytest.mark.parametrize("path", sorted((ROOT / "config" / "ablation" / "leave_one_out")
                                        .glob("*.yaml")), ids=lambda p: p.stem)
def test_each_leave_one_out_file_undoes_one_change_of_the_shipped_defaults(path: Path) -> None:
    # without_NN_<name>: file NN's change taken back, everything else as shipped.
    scenarios = _scenarios()
    index = int(path.stem.split("_")[1])
    assert FILES[index].stem[3:] == path.stem[len("without_00_"):]
    shipped, literal = scenarios[-1].params, scenarios[0].params
    undone = _changed(shipped, load_scenario(path).params)
    if path.stem == "without_05_horizons":  # tau_ct <= tau_p: the 0.3 s one goes to 0.1 s
        undone.discard(("position_loop", "cross_track_horizon_s"))
        assert load_scenario(path).params["position_loop"]["cross_track_horizon_s"] == 0.1
    assert undone == _changed(scenarios[index - 1].params, scenarios[index].params)
    for node, key in undone:
        value = load_scenario(path).params[node][key]
        assert value == literal[node][key] or key == "convergence_eps_rel", (node, key, value)
