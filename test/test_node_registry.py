"""The node registry is the one list of nodes: setup.py, composition, the stack and the
README agree with it, and reading it (or the harness) loads neither rclpy nor a node."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy

from omni_humanoid_ros.topics import ALL_TOPICS, UNRECORDED_TOPICS
from omni_humanoid_tools.harness import composed, processes
from omni_humanoid_tools.harness.scenario import CONTROLLERS
from omni_humanoid_tools.harness.stack import LOCKSTEP_NODES, node_set
from omni_humanoid_tools.node_registry import NODES, console_scripts

ROOT = Path(__file__).resolve().parents[1]
#: Topics a node subscribes only in a mode other than the defaults (the registry lists them).
CONDITIONAL = {"velocity_loop": {"/cascade/reference"},  # reference_trajectory
               "arm_controller": {"/sim/joint_states"},  # while an arm moves
               # in lockstep with a run end; with lockstep_wait_for_recorder
               "plant": {"/goal_reached", "/recorder/progress"}}
#: Topics a node publishes only in a mode other than the defaults.
CONDITIONAL_PUBLISHED = {"recorder": {"/recorder/progress"}}  # in lockstep


def setup_console_scripts() -> list[str]:
    """setup.py's CONSOLE_SCRIPTS, read without running setup.py."""
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                isinstance(target, ast.Name) and target.id == "CONSOLE_SCRIPTS"
                for target in node.targets):
            value: list[str] = ast.literal_eval(node.value)
            return value
    raise AssertionError("setup.py has no CONSOLE_SCRIPTS")


def test_setup_py_console_scripts_are_the_registrys() -> None:
    scripts = setup_console_scripts()
    assert scripts == console_scripts()
    assert len(scripts) == 12
    assert "foxglove_bridge = omni_humanoid_tools.foxglove_bridge_node:main" in scripts
    assert scripts[0] == "plant = omni_humanoid_sim.plant_node:main"
    assert "recorder = omni_humanoid_tools.bag.recorder_node:main" in scripts
    assert scripts[-1] == "omni-humanoid = omni_humanoid_tools.harness.cli:main"


def imported_modules(*modules: str) -> list[str]:
    """The rclpy, PyBullet and node modules a fresh interpreter has after importing
    ``modules``."""
    code = (
        "import importlib, sys\n"
        f"for m in {list(modules)!r}: importlib.import_module(m)\n"
        "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'rcl_interfaces', 'pybullet', 'pybullet_utils') "
        "or m.rsplit('.', 1)[-1].endswith('_node'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    return out.stdout.split()


def test_the_harness_loads_no_rclpy_and_no_node_module() -> None:
    assert imported_modules("omni_humanoid_tools.harness.param_files",
                            "omni_humanoid_tools.harness.stack",
                            "omni_humanoid_tools.harness.scenario",
                            "omni_humanoid_tools.harness.cli",
                            "omni_humanoid_tools.node_registry") == []


@pytest.mark.parametrize("module", ["omni_humanoid_control.config", "omni_humanoid_sim.config",
                                    "omni_humanoid_tools.config"])
def test_a_config_module_loads_no_rclpy(module: str) -> None:
    assert imported_modules(module) == []


def test_the_check_sees_a_node_module() -> None:
    assert "omni_humanoid_sim.imu_node" in imported_modules("omni_humanoid_sim.imu_node")
    assert "rclpy" in imported_modules("omni_humanoid_sim.imu_node")


def test_the_stack_and_composition_come_from_the_registry() -> None:
    assert list(composed.NODES) == [n for n, info in NODES.items() if info.composable] == [
        "plant", "encoders", "imu", "fusion_observer", "position_loop", "velocity_loop",
        "acceleration_loop", "pid_baseline", "arm_controller"]
    assert (*composed.NODES, "recorder") == LOCKSTEP_NODES
    assert {c for info in NODES.values() for c in info.controllers} == set(CONTROLLERS)
    common = ["plant", "encoders", "imu", "fusion_observer"]
    assert node_set("pid") == [*common, "pid_baseline", "arm_controller"]
    assert node_set("cascade") == [*common, "position_loop", "velocity_loop",
                                   "acceleration_loop", "arm_controller"]
    assert processes.node_module("recorder") == "omni_humanoid_tools.bag.recorder_node"
    assert processes.node_module("plant") == "omni_humanoid_sim.plant_node"


@pytest.fixture
def ros(tmp_path: Path) -> Iterator[None]:
    # 231-232: outside the other modules' domain ranges (FastDDS allows at most 232).
    rclpy.init(args=["test", "--ros-args", "-p", "use_sim_time:=true",
                     "-p", f"output:={tmp_path / 'bag'}"], domain_id=231 + os.getpid() % 2)
    try:
        yield
    finally:
        rclpy.shutdown()


@pytest.mark.parametrize("name", list(NODES))
def test_a_node_is_its_registry_entry(ros: None, name: str) -> None:
    """The class the entry names makes the node of that name, with the entry's parameters
    declared and the entry's topics (as the nodes start, with the default parameters)."""
    info = NODES[name]
    node = info.load_class()()
    try:
        assert node.get_name() == name
        assert [s.name for s in info.config.specs() if not node.has_parameter(s.name)] == []
        known = {t.name for t in (*ALL_TOPICS, *UNRECORDED_TOPICS)}
        subscribed = {s.topic_name for s in node.subscriptions} & known
        published = {p.topic_name for p in node.publishers} & known
        assert subscribed == {t.name for t in info.subscribes} - CONDITIONAL.get(name, set())
        assert published == ({t.name for t in info.publishes}
                             - CONDITIONAL_PUBLISHED.get(name, set()))
    finally:
        node.destroy_node()
