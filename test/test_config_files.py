"""config/*.yaml parameter files are generated from the nodes' declarations and current.

Every default is written once, in a node's config dataclass; ``omni-humanoid params``
writes the files from those fields. These tests fail when a file was edited by hand or a
default changed without regenerating the files.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from omni_humanoid_control.config import LoopConfig
from omni_humanoid_core.param_schema import LockstepParam
from omni_humanoid_tools.harness import cli
from omni_humanoid_tools.harness.param_files import HEADERS, PARAM_FILES, rendered_files
from omni_humanoid_tools.harness.stack import LOCKSTEP_NODES
from omni_humanoid_tools.node_registry import NODES

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"


@pytest.mark.parametrize("name", sorted(PARAM_FILES))
def test_committed_file_is_current(name: str) -> None:
    assert (CONFIG / name).read_text(encoding="utf-8") == rendered_files()[name], (
        f"config/{name} is not what `omni-humanoid params` writes: run it")


def test_files_restate_every_default() -> None:
    cascade = yaml.safe_load((CONFIG / "cascade.yaml").read_text())
    shared = cascade["/**"]["ros__parameters"]
    assert shared["acceleration_rate_hz"] == LoopConfig().acceleration_rate_hz == 250.0
    assert shared["max_velocity"] == [0.4, 0.4, 1.0]
    assert cascade["acceleration_loop"]["ros__parameters"] == {
        "accel_gain": 0.1, "yaw_acceleration_feedback": "command", "windup_horizon_s": 0.125}
    sensors = yaml.safe_load((CONFIG / "sensors.yaml").read_text())
    assert sensors["encoders"]["ros__parameters"]["pulses_per_rev"] == 2048
    assert "robot_config" not in shared  # left to the command line


def test_params_check_reports_a_stale_file(tmp_path: Path) -> None:
    assert cli.main(["params", "--out", str(tmp_path)]) == 0
    assert cli.main(["params", "--out", str(tmp_path), "--check"]) == 0
    (tmp_path / "plant.yaml").write_text("plant: {ros__parameters: {rtf: 2.0}}\n")
    assert cli.main(["params", "--out", str(tmp_path), "--check"]) == 1


def test_every_node_takes_the_lockstep_parameter() -> None:
    """In lockstep the sensor, command and clock topics change QoS (transient local), and
    a volatile publisher never matches such a subscription: a node without the parameter
    would silently drop out of a lockstep run (the arm controller once did)."""
    nodes = {block.node: block.configs for _h, blocks in PARAM_FILES.values()
             for block in blocks if block.node != "/**"}
    assert set(nodes) == set(LOCKSTEP_NODES) == set(NODES)
    for node, configs in nodes.items():
        assert any(issubclass(c, LockstepParam) for c in configs), node
        assert NODES[node].lockstep == issubclass(NODES[node].config, LockstepParam)


def test_every_node_has_its_block_in_its_file() -> None:
    blocks = {name: [block.node for block in blocks] for name, (_h, blocks) in PARAM_FILES.items()}
    assert list(blocks) == list(HEADERS)
    assert blocks["cascade.yaml"] == ["/**", "position_loop", "velocity_loop",
                                      "acceleration_loop", "pid_baseline"]
    assert blocks["sensors.yaml"] == ["encoders", "imu"]
    for node, info in NODES.items():
        assert node in blocks[info.param_file], node
