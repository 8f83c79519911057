"""launch/omni_humanoid.launch.py: the harness's nodes and parameter files, from the registry.

launch_ros is not installed with the pip-only ROS, so the plan (:func:`node_plan`) is
checked here against the node registry and the harness; where launch_ros is importable
the launch description is also built and its actions checked.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType

import pytest

from omni_humanoid_tools.harness.stack import node_set, params_files_for, shipped_params_files
from omni_humanoid_tools.node_registry import NODES, console_scripts

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / "launch" / "omni_humanoid.launch.py"


@pytest.fixture(scope="module")
def launch_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("omni_humanoid_launch", LAUNCH_FILE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("controller", ["cascade", "pid"])
def test_plan_starts_the_harness_nodes_in_its_order(launch_module: ModuleType,
                                                    controller: str) -> None:
    plan = launch_module.node_plan(controller, foxglove=True, bag="/tmp/b")
    names = [name for name, _files, _values in plan]
    assert names == ["recorder", *node_set(controller), "foxglove_bridge"]
    assert [n for n, _f, _v in launch_module.node_plan(controller, record=False)] == (
        node_set(controller))
    scripts = {line.split(" = ")[0] for line in console_scripts()}
    assert set(names) <= set(NODES) and set(names) <= scripts


@pytest.mark.parametrize("controller", ["cascade", "pid"])
def test_each_node_gets_the_harness_parameter_files(launch_module: ModuleType,
                                                    controller: str, tmp_path: Path) -> None:
    for name, files, values in launch_module.node_plan(controller, foxglove=True, bag="b"):
        assert files == shipped_params_files([name]) == params_files_for(name, {}, tmp_path)
        assert files and all(f.is_file() for f in files)
        assert any(NODES[name].param_file == f.name for f in files), name
        if name == "recorder":
            assert values == {"output": "b", "controller": controller}
        else:
            assert values == {}


def test_plan_refuses_an_unknown_controller(launch_module: ModuleType) -> None:
    with pytest.raises(ValueError, match="controller must be cascade or pid, got 'mpc'"):
        launch_module.node_plan("mpc")


def test_launch_file_is_installed_and_names_no_node_itself() -> None:
    setup = (REPO / "setup.py").read_text()
    assert 'glob("launch/*.launch.py")' in setup
    text = LAUNCH_FILE.read_text()
    code = "\n".join(line for line in text.splitlines()
                     if not line.lstrip().startswith("#"))
    body = code.split('"""', 2)[2]  # without the module docstring
    named = set(re.findall(r'"([a-z_]+)"', body))
    assert named & set(NODES) <= {"recorder", "foxglove_bridge"}  # the two optional ones


def test_launch_description_where_launch_ros_is_installed(launch_module: ModuleType) -> None:
    if importlib.util.find_spec("launch_ros") is None:
        pytest.skip("launch_ros is not installed (the pip-only ROS of the venv)")
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    from launch import LaunchContext

    description = launch_module.generate_launch_description()
    context = LaunchContext()
    actions = description.entities
    for action in actions:
        if isinstance(action, DeclareLaunchArgument):
            context.launch_configurations[action.name] = action.default_value[0].text
    function = next(a for a in actions if isinstance(a, OpaqueFunction))
    nodes = function.execute(context) or []
    assert [n.node_executable for n in nodes] == ["recorder", *node_set("cascade")]
