"""Launch the omni_humanoid stack on a full ROS 2 install (launch_ros is not in the venv).

    ros2 launch omni_humanoid omni_humanoid.launch.py [controller:=cascade|pid]
        [record:=true] [bag:=DIR] [foxglove:=false] [foxglove_port:=8765]

It starts what ``omni-humanoid run`` starts, free-running: the recorder first (with
``record``), then the registry's nodes of the controller in start order, each with the
shipped parameter files the harness gives it (``harness/stack.py``
``shipped_params_files``), and with ``foxglove`` the foxglove_bridge (README "View it
live"). Executables and files come from ``omni_humanoid_tools/node_registry.py``, so this
file names no node. No goals are sent: publish them on /goal_point or /goal_path
(docs/design.md "Goals"), or use ``omni-humanoid run`` for a scenario.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from omni_humanoid_tools.harness.stack import node_set, shipped_params_files
from omni_humanoid_tools.node_registry import NODES

PACKAGE = "omni_humanoid"
RECORDER = "recorder"
BRIDGE = "foxglove_bridge"


def node_plan(controller: str, *, record: bool = True, foxglove: bool = False,
              bag: str = "", foxglove_port: int | None = None
              ) -> list[tuple[str, list[Path], dict[str, Any]]]:
    """The nodes to start, in order: (executable, parameter files, parameter overrides).

    Raises:
        ValueError: ``controller`` is neither ``cascade`` nor ``pid``.
    """
    if controller not in ("cascade", "pid"):
        raise ValueError(f"controller must be cascade or pid, got {controller!r}")
    names = ([RECORDER] if record else []) + node_set(controller) + (
        [BRIDGE] if foxglove else [])
    overrides: dict[str, dict[str, Any]] = {
        RECORDER: {"output": bag or datetime.now(UTC).strftime("bags/launch_%Y%m%dT%H%M%SZ"),
                   "controller": controller},
        BRIDGE: {} if foxglove_port is None else {"port": foxglove_port},
    }
    for name in names:
        if name not in NODES:
            raise ValueError(f"{name} is not in the node registry")
    return [(name, shipped_params_files([name]), overrides.get(name, {})) for name in names]


def _nodes(context: Any) -> list[Any]:
    from launch_ros.actions import Node

    def arg(name: str) -> str:
        return str(context.launch_configurations[name])

    port = arg("foxglove_port")
    plan = node_plan(arg("controller"), record=arg("record").lower() == "true",
                     foxglove=arg("foxglove").lower() == "true", bag=arg("bag"),
                     foxglove_port=int(port) if port else None)
    return [Node(package=PACKAGE, executable=name, name=name, output="screen",
                 parameters=[*(str(f) for f in files), *([values] if values else [])])
            for name, files, values in plan]


def generate_launch_description() -> Any:
    """The launch description (``ros2 launch`` calls this)."""
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    from launch import LaunchDescription

    return LaunchDescription([
        DeclareLaunchArgument("controller", default_value="cascade",
                              description="cascade (the three loops) or pid"),
        DeclareLaunchArgument("record", default_value="true",
                              description="start the recorder"),
        DeclareLaunchArgument("bag", default_value="",
                              description="bag directory (default bags/launch_<UTC stamp>)"),
        DeclareLaunchArgument("foxglove", default_value="false",
                              description="start the foxglove_bridge (127.0.0.1)"),
        DeclareLaunchArgument("foxglove_port", default_value="",
                              description="its port (default: config/foxglove_bridge.yaml)"),
        OpaqueFunction(function=_nodes),
    ])
