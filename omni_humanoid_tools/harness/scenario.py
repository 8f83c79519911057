"""Scenario files (docs/design.md#scenario-files): parsing and validation.

A bad file raises :class:`ScenarioError` whose message names the bad key; the harness
turns it into exit code 2.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from omni_humanoid_tools.errors import ScenarioError
from omni_humanoid_tools.harness.param_files import check_node_params

CONTROLLERS = ("cascade", "pid")
#: The plant's default real-time factor for a run (docs/performance.md); 0 = unthrottled.
DEFAULT_RTF = 1.0
#: The Linux scheduling policy of every node process of a run (a key of
#: ``omni_humanoid_ros.scheduling.SCHED_POLICIES``). SCHED_BATCH: a node woken by a
#: message does not preempt the running one before its time slice ends (docs/performance.md).
DEFAULT_SCHED_POLICY = "batch"
SENSOR_NOISE = ("default", "none")
_KEYS = {
    "name", "initial_pose", "goals", "tolerance", "timeout", "controller", "seed",
    "params", "sensor_noise", "end_after_last_goal_s",
}
#: Sim time a lockstep run goes on after its last goal's /goal_reached (s).
DEFAULT_END_AFTER_LAST_GOAL_S = 0.5


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        name: used in the output folder name.
        initial_pose: (x m, y m, yaw rad) in odom.
        goals: ((x, y), ...) in odom, metres.
        tolerance: m, a goal counts as reached within this distance.
        timeout: s of sim time for the whole route.
        controller: 'cascade' or 'pid'.
        seed: seeds every noise source.
        sensor_noise: 'default' (config/sensors.yaml noise) or 'none'.
        params: per-node parameter overrides, {node_name: {param: value}}; the node
            ``"/**"`` sets a parameter on every node of the run that declares it.
        end_after_last_goal_s: s of sim time a lockstep run goes on after the last goal's
            /goal_reached; it ends there or at ``timeout`` (docs/lockstep.md#the-end).
    """

    name: str
    initial_pose: tuple[float, float, float]
    goals: tuple[tuple[float, float], ...]
    tolerance: float
    timeout: float
    controller: str = "cascade"
    seed: int = 0
    sensor_noise: str = "default"
    params: dict[str, dict[str, Any]] = field(default_factory=dict)
    end_after_last_goal_s: float = DEFAULT_END_AFTER_LAST_GOAL_S


#: The largest scenario seed: the imu takes ``seed + 1``, and a sensor's seed is at most
#: 2**31 - 1 (omni_humanoid_sim/config.py).
MAX_SEED = 2**31 - 2


def _finite(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{key}: expected a number, got {value!r}")
    try:
        number = float(value)  # an integer beyond the float range overflows
    except OverflowError:
        raise ScenarioError(f"{key}: must be finite, got an integer of "
                            f"{len(str(value))} digits") from None
    if not math.isfinite(number):
        raise ScenarioError(f"{key}: must be finite, got {value!r}")
    return number


def parse_scenario(data: Any, *, source: str = "<scenario>") -> Scenario:
    """Validate a parsed scenario mapping.

    Raises:
        ScenarioError: naming ``source`` and the bad key, for unknown keys, missing keys,
            wrong types and out-of-range values.
    """
    try:
        return _parse(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _parse(data: Any) -> Scenario:
    if not isinstance(data, dict):
        raise ScenarioError("the top level must be a mapping")
    unknown = sorted(repr(k) for k in set(data) - _KEYS)  # keys of any YAML type
    if unknown:
        raise ScenarioError(f"unknown key {unknown[0]} (known: {sorted(_KEYS)})")
    for key in ("name", "goals", "tolerance", "timeout"):
        if key not in data:
            raise ScenarioError(f"missing key {key!r}")
    name = data["name"]
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ScenarioError(f"name: must be letters, digits, '_', '-' or '.', got {name!r}")
    pose = data.get("initial_pose", {"x": 0.0, "y": 0.0, "yaw": 0.0})
    if not isinstance(pose, dict) or set(pose) - {"x", "y", "yaw"}:
        raise ScenarioError(f"initial_pose: expected {{x, y, yaw}}, got {pose!r}")
    initial = tuple(_finite(pose.get(k, 0.0), f"initial_pose.{k}") for k in ("x", "y", "yaw"))
    goals_raw = data["goals"]
    if not isinstance(goals_raw, list) or not goals_raw:
        raise ScenarioError("goals: expected a non-empty list of [x, y]")
    goals = []
    for i, g in enumerate(goals_raw):
        if not isinstance(g, list | tuple) or len(g) != 2:
            raise ScenarioError(f"goals[{i}]: expected [x, y], got {g!r}")
        goals.append((_finite(g[0], f"goals[{i}][0]"), _finite(g[1], f"goals[{i}][1]")))
    tolerance = _finite(data["tolerance"], "tolerance")
    if tolerance <= 0.0:
        raise ScenarioError(f"tolerance: must be positive, got {tolerance}")
    timeout = _finite(data["timeout"], "timeout")
    if timeout <= 0.0:
        raise ScenarioError(f"timeout: must be positive, got {timeout}")
    controller = data.get("controller", "cascade")
    if controller not in CONTROLLERS:
        raise ScenarioError(f"controller: must be one of {CONTROLLERS}, got {controller!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ScenarioError(f"seed: must be an integer in [0, {MAX_SEED}], got {seed!r}")
    noise = data.get("sensor_noise", "default")
    if noise not in SENSOR_NOISE:
        raise ScenarioError(f"sensor_noise: must be one of {SENSOR_NOISE}, got {noise!r}")
    params = data.get("params")
    params = check_node_params({} if params is None else params, "params")
    end_after = _finite(data.get("end_after_last_goal_s", DEFAULT_END_AFTER_LAST_GOAL_S),
                        "end_after_last_goal_s")
    if not 0.0 <= end_after <= timeout:
        raise ScenarioError(f"end_after_last_goal_s: must be in [0, timeout={timeout:g}], "
                            f"got {end_after}")
    return Scenario(
        name=name, initial_pose=(initial[0], initial[1], initial[2]), goals=tuple(goals),
        tolerance=tolerance, timeout=timeout, controller=controller, seed=seed,
        sensor_noise=noise, params=params, end_after_last_goal_s=end_after,
    )


def read_yaml_file(path: Path, what: str) -> Any:
    """The parsed YAML of a user's file (``what`` names it in the error).

    Raises:
        ScenarioError: unreadable, not UTF-8, not YAML, or nested too deeply; one line.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read {what} {path}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{what} {path} is not UTF-8 text: {exc.reason} at byte "
                            f"{exc.start}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{what} {path} is not valid YAML: "
                            f"{' '.join(str(exc).split())}") from None
    except ValueError as exc:  # PyYAML's int() of a literal beyond Python's digit limit
        raise ScenarioError(f"{what} {path} is not valid YAML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{what} {path} is not valid YAML: nested too deeply") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; ScenarioError for unreadable or bad files."""
    p = Path(path)
    return parse_scenario(read_yaml_file(p, "scenario"), source=str(p))
