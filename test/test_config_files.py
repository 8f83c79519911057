"""config/*.yaml parameter files and README.md's node table are generated and current.

Every default is written once, in a node's config dataclass, and every node is listed once,
in the node registry; ``omni-humanoid params`` writes the files from those fields and the
README's node table from the registry. These tests fail when a file was edited by hand or
a default changed without regenerating the files.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from omni_humanoid_control.config import LoopConfig
from omni_humanoid_core.param_schema import LockstepParam
from omni_humanoid_ros.topics import QosKind
from omni_humanoid_tools.harness import cli
from omni_humanoid_tools.harness.node_table import END, START, render_node_table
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
    would silently drop out of a lockstep run (the arm controller once did). The one
    exception, the foxglove_bridge, is a viewer outside the chain: it publishes only topics
    whose QoS lockstep leaves alone, and its volatile best-effort subscriptions match the
    lockstep publishers (a reader may ask for less than a writer offers)."""
    nodes = {block.node: block.configs for _h, blocks in PARAM_FILES.values()
             for block in blocks if block.node != "/**"}
    assert set(nodes) == set(NODES)
    assert set(NODES) - set(LOCKSTEP_NODES) == {"foxglove_bridge"}
    for node, configs in nodes.items():
        assert NODES[node].lockstep == issubclass(NODES[node].config, LockstepParam)
        if node in LOCKSTEP_NODES:
            assert any(issubclass(c, LockstepParam) for c in configs), node
        else:
            assert NODES[node].controllers == ()
            assert {t.qos for t in NODES[node].publishes} <= {QosKind.GOAL, QosKind.PATH}


def test_every_node_has_its_block_in_its_file() -> None:
    blocks = {name: [block.node for block in blocks] for name, (_h, blocks) in PARAM_FILES.items()}
    assert list(blocks) == list(HEADERS)
    assert blocks["cascade.yaml"] == ["/**", "position_loop", "velocity_loop",
                                      "acceleration_loop", "pid_baseline"]
    assert blocks["sensors.yaml"] == ["encoders", "imu"]
    for node, info in NODES.items():
        assert node in blocks[info.param_file], node


def test_readme_node_table_is_current() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text[text.index(START) + len(START):text.index(END)]
    assert block.strip() == render_node_table(list(cli.SUBCOMMANDS)).strip(), (
        "README.md's node table is not what `omni-humanoid params` writes: run it")
    rows = {line.split(" | ")[0].strip("| `"): line for line in block.strip().splitlines()[2:]}
    assert list(rows) == [*NODES, "omni-humanoid"]
    assert "| 10 Hz |" in rows["position_loop"] and "| 250 Hz |" in rows["acceleration_loop"]
    assert rows["velocity_loop"].startswith(
        "| `velocity_loop` | `/clock`, `/observer/odom`, `/cascade/wheel_rate_ref`, "
        "`/cascade/reference` | `/cascade/velocity_ref`, `/cascade/accel_ref`, `/diagnostics` |")


def test_params_check_reports_a_stale_readme_table(tmp_path: Path) -> None:
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{START}\n| old |\n{END}\n\nrest\n", encoding="utf-8")
    out = tmp_path / "config"
    assert cli.main(["params", "--out", str(out), "--check"]) == 1  # no files, stale table
    assert cli.main(["params", "--out", str(out)]) == 0
    text = readme.read_text(encoding="utf-8")
    assert text.startswith(f"# title\n\n{START}\n\n| executable |") and text.endswith(
        f"| the harness: {', '.join(f'`{c}`' for c in cli.SUBCOMMANDS)} |\n\n{END}\n\nrest\n")
    assert cli.main(["params", "--out", str(out), "--check"]) == 0
    readme.write_text(text.replace("| 10 Hz |", "| 20 Hz |"), encoding="utf-8")
    assert cli.main(["params", "--out", str(out), "--check"]) == 1
    readme.write_text(f"{START}\n", encoding="utf-8")  # no end marker
    assert cli.main(["params", "--out", str(out), "--check"]) == 1
    assert cli.main(["params", "--out", str(out)]) == 2
    readme.write_text("a README without the block\n", encoding="utf-8")  # not checked
    assert cli.main(["params", "--out", str(out), "--check"]) == 0
    assert cli.main(["params", "--out", str(out), "--readme", str(readme)]) == 2
    assert cli.main(["params", "--out", str(out), "--readme", str(tmp_path / "none.md")]) == 2
