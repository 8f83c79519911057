"""Which nodes a run starts, and with which parameter files (no processes are started here).

The shipped ``config/*.yaml`` files that name a node (or ``/**``) come first, then a
per-run file with what the scenario sets: start pose, seeds, tolerance, noise, the bag
directory, and the scenario's own ``params`` overrides last.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from omni_humanoid_control.config import LoopConfig, PidBaselineConfig
from omni_humanoid_core.robot_config import default_robot_config_path
from omni_humanoid_tools.analysis.run_data import node_parameters
from omni_humanoid_tools.harness.param_files import ALL_NODES, declared_parameters
from omni_humanoid_tools.harness.scenario import Scenario
from omni_humanoid_tools.node_registry import NODES

#: The nodes that take the ``lockstep`` parameter (every node: its topics' QoS changes).
LOCKSTEP_NODES = tuple(name for name, info in NODES.items() if info.lockstep)


def config_dir() -> Path:
    """The directory of the shipped parameter files (robot.yaml's directory)."""
    return default_robot_config_path().parent


def node_set(controller: str) -> list[str]:
    """Executables to start, in start order (the recorder is started separately first):
    the registry's nodes for ``controller`` ("pid"; anything else is the cascade)."""
    controller = "pid" if controller == "pid" else "cascade"
    return [name for name, info in NODES.items() if controller in info.controllers]


def run_params(params: Mapping[str, Mapping[str, Any]], controller: str
               ) -> dict[str, dict[str, Any]]:
    """The scenario params of one run: ``/**`` values for every node of the run that
    declares them, then each node's own, for the nodes the controller runs.

    Example:
        >>> run_params({"/**": {"reference_trajectory": True}, "pid_baseline": {"kp": 2.0}},
        ...            "pid")
        {'pid_baseline': {'reference_trajectory': True, 'kp': 2.0}}
    """
    declared = declared_parameters()
    merged: dict[str, dict[str, Any]] = {}
    for node in ["recorder", *node_set(controller)]:
        values = {k: v for k, v in params.get(ALL_NODES, {}).items() if k in declared[node]}
        values.update(params.get(node, {}))
        if values:
            merged[node] = values
    return merged


def node_overrides(scenario: Scenario, bag_dir: Path, rtf: float, *,
                   lockstep: bool = False) -> dict[str, dict[str, Any]]:
    """Per-node parameters of a run: those the scenario's fields imply, then its
    ``params`` (:func:`run_params`), then a noise-free scenario's missed-pulse 0."""
    pose = list(scenario.initial_pose)
    heading = {"hold_initial_heading": False, "heading_ref_rad": scenario.initial_pose[2]}
    overrides: dict[str, dict[str, Any]] = {
        "plant": {"initial_pose": pose, "rtf": rtf},
        "fusion_observer": {"initial_pose": pose},
        "encoders": {"seed": scenario.seed},
        "imu": {"seed": scenario.seed + 1},
        # The heading held is the scenario's initial yaw, not the first estimate (one
        # compass sample: 0.5 degrees off in four_points with seed 0).
        "position_loop": {"goal_tolerance_m": scenario.tolerance, **heading},
        "pid_baseline": {"goal_tolerance_m": scenario.tolerance, **heading},
        "recorder": {"output": str(bag_dir), "controller": scenario.controller,
                     "scenario": scenario.name},
    }
    if scenario.sensor_noise == "none":
        overrides["encoders"]["noise_free"] = True
        overrides["imu"]["noise_free"] = True
    params = run_params(scenario.params, scenario.controller)
    if lockstep:
        for node in LOCKSTEP_NODES:
            overrides.setdefault(node, {})["lockstep"] = True
        # The plant waits, at each tick of the /wheel_cmd producer, for its command.
        rate = (params.get("pid_baseline", {}).get("rate_hz", PidBaselineConfig().rate_hz)
                if scenario.controller == "pid" else
                params.get("acceleration_loop", {}).get(
                    "acceleration_rate_hz", LoopConfig().acceleration_rate_hz))
        overrides["plant"]["lockstep_command_rate_hz"] = float(rate)
        # The harness runs the recorder: the plant steps at most its window past the
        # recorder's progress, so nothing is lost at any load (docs/lockstep.md#nothing-lost).
        overrides["plant"]["lockstep_wait_for_recorder"] = True
        # The run ends where the scenario says (docs/lockstep.md#the-end): the plant and
        # the recorder each learn it from /goal_reached.
        end = {"end_goals": len(scenario.goals),
               "end_after_last_goal_s": scenario.end_after_last_goal_s,
               "end_time_s": scenario.timeout}
        overrides["plant"].update(end)
        overrides["recorder"].update(end)
    for node, values in params.items():
        overrides.setdefault(node, {}).update(values)
    if scenario.sensor_noise == "none":  # noise-free encoders miss no pulse
        overrides["fusion_observer"]["encoder_missed_pulse_probability"] = 0.0
    return overrides


def write_params(path: Path, node: str, params: dict[str, Any]) -> Path:
    """A ROS 2 parameter file holding ``params`` for ``node``."""
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}, sort_keys=True))
    return path


def params_files_for(node: str, overrides: dict[str, Any], work: Path) -> list[Path]:
    """The shipped config files that name ``node`` (or ``/**``), then the run's overrides."""
    return params_files_for_nodes([node], {node: overrides}, work)


def shipped_params_files(nodes: list[str]) -> list[Path]:
    """The shipped config files that name one of ``nodes`` (or ``/**``), in name order."""
    files = []
    for path in sorted(config_dir().glob("*.yaml")):
        if path.name == "robot.yaml":
            continue
        data = yaml.safe_load(path.read_text()) or {}
        if isinstance(data, dict) and (ALL_NODES in data or any(n in data for n in nodes)):
            files.append(path)
    return files


def params_files_for_nodes(nodes: list[str], overrides: dict[str, dict[str, Any]],
                           work: Path) -> list[Path]:
    """The parameter files of several nodes in one process (their blocks are node-named)."""
    files = shipped_params_files(nodes)
    for node in nodes:
        if overrides.get(node):
            files.append(write_params(work / f"{node}.params.yaml", node, overrides[node]))
    return files


def resolved_params(nodes: list[str], overrides: dict[str, dict[str, Any]]
                    ) -> dict[str, dict[str, Any]]:
    """Each node's parameters as its files set them (declared defaults of keys no file sets
    are not included): the shipped files in order, each file's ``/**`` block then the
    node's own block, then the run's overrides."""
    resolved = {}
    for node in nodes:
        params: dict[str, Any] = {}
        for path in shipped_params_files([node]):
            params.update(node_parameters(yaml.safe_load(path.read_text()), node))
        params.update(overrides.get(node, {}))
        resolved[node] = params
    return resolved


def write_params_record(path: Path, nodes: list[str],
                        overrides: dict[str, dict[str, Any]]) -> Path:
    """Write the run's record of :func:`resolved_params`: one ROS 2 parameter file with a
    block per node (``analyze`` reads the limits from it)."""
    record = {node: {"ros__parameters": params}
              for node, params in resolved_params(nodes, overrides).items()}
    path.write_text(yaml.safe_dump(record, sort_keys=True), encoding="utf-8")
    return path
