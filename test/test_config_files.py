"""config/*.yaml parameter files: every key is a declared parameter, every value its default.

The nodes declare their defaults in code (one ParamSpec list per node); the shipped
parameter files restate them for `--params-file` users. This test keeps them one truth.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from omni_humanoid_control import (
    acceleration_loop_node,
    fusion_observer_node,
    goal_interface,
    loop_node,
    pid_baseline_node,
    position_loop_node,
    velocity_loop_node,
)
from omni_humanoid_ros.params import ParamSpec
from omni_humanoid_sim import encoders_node, imu_node

CONFIG = Path(__file__).resolve().parents[1] / "config"

SPECS: dict[str, tuple[ParamSpec, ...]] = {
    "/**": loop_node.COMMON_PARAMS,
    "position_loop": (*loop_node.COMMON_PARAMS, *position_loop_node.PARAMS),
    "velocity_loop": (*loop_node.COMMON_PARAMS, *velocity_loop_node.PARAMS),
    "acceleration_loop": (*loop_node.COMMON_PARAMS, *acceleration_loop_node.PARAMS),
    "pid_baseline": (*loop_node.COMMON_PARAMS, *pid_baseline_node.PARAMS),
    "fusion_observer": fusion_observer_node.PARAMS,
    "encoders": encoders_node.PARAMS,
    "imu": imu_node.PARAMS,
}

ENTRIES = [
    (path.name, node, key, value)
    for path in sorted(CONFIG.glob("*.yaml")) if path.name != "robot.yaml"
    for node, block in (yaml.safe_load(path.read_text()) or {}).items()
    for key, value in block["ros__parameters"].items()
]


def test_there_is_something_to_check() -> None:
    assert len(ENTRIES) > 40
    assert goal_interface.GOAL_PARAMS[0].name in {e[2] for e in ENTRIES}


@pytest.mark.parametrize(("file", "node", "key", "value"), ENTRIES,
                         ids=[f"{e[0]}:{e[1]}.{e[2]}" for e in ENTRIES])
def test_entry_is_declared_with_this_default(file: str, node: str, key: str,
                                             value: object) -> None:
    assert node in SPECS, f"{file}: no known node {node!r}"
    specs = {s.name: s for s in SPECS[node]}
    assert key in specs, f"{file}: {node} declares no parameter {key!r}"
    default = specs[key].default
    if isinstance(default, float) and isinstance(value, int | float):
        assert float(value) == pytest.approx(default)
    else:
        assert value == default
