"""The end of a lockstep run (omni_humanoid_core.run_end, docs/lockstep.md#the-end): the
rule, the scenario key and the parameters the harness gives the plant and the recorder."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from omni_humanoid_core.run_end import RunEnd
from omni_humanoid_tools.errors import ScenarioError
from omni_humanoid_tools.harness.scenario import parse_scenario
from omni_humanoid_tools.harness.stack import node_overrides

FOUR_POINTS = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "four_points.yaml"


def test_the_end_is_the_last_goal_plus_the_margin_or_the_timeout() -> None:
    end = RunEnd(goals=2, after_s=0.5, timeout_s=12.0)
    assert end.end_ns == 12_000_000_000 and "timeout" in end.reason
    end.reached(4_600_000_000)
    assert end.end_ns == 12_000_000_000  # one goal of two
    end.reached(11_800_000_000)  # the margin would pass the timeout: the timeout ends it
    assert end.end_ns == 12_000_000_000 and end.reason == "the timeout, 12.000 s"
    end.reached(11_900_000_000)  # a further /goal_reached changes nothing
    assert end.last_goal_ns == 11_800_000_000
    assert not end.after(12_000_000_000) and end.after(12_000_000_001)
    no_timeout = RunEnd(goals=1, after_s=0.0, timeout_s=0.0)
    assert no_timeout.end_ns is None and not no_timeout.after(10**15)
    no_timeout.reached(3_100_000_000)
    assert no_timeout.end_ns == 3_100_000_000  # a zero margin ends at the reach itself
    for bad in ({"goals": -1}, {"after_s": float("nan")}, {"timeout_s": -1.0},
                {"after_s": float("inf")}):
        with pytest.raises(ValueError):
            RunEnd(**{"goals": 1, "after_s": 0.5, "timeout_s": 1.0, **bad})


def test_the_scenario_key_is_validated_and_reaches_the_plant_and_the_recorder() -> None:
    data = yaml.safe_load(FOUR_POINTS.read_text())
    scenario = parse_scenario(data)
    assert scenario.end_after_last_goal_s == 0.5
    overrides = node_overrides(scenario, Path("bag"), 0.0, lockstep=True)
    end = {"end_goals": 4, "end_after_last_goal_s": 0.5, "end_time_s": scenario.timeout}
    for node in ("plant", "recorder"):
        assert {k: overrides[node][k] for k in end} == end
    free = node_overrides(scenario, Path("bag"), 1.0, lockstep=False)
    assert "end_goals" not in free["plant"] and "end_goals" not in free["recorder"]
    for value, message in ((-0.1, "must be in"), (1e9, "must be in"),
                           ("soon", "expected a number"), (float("nan"), "must be finite")):
        with pytest.raises(ScenarioError, match=f"end_after_last_goal_s: {message}"):
            parse_scenario({**data, "end_after_last_goal_s": value})
