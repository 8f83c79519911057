"""``config/*.yaml``, written from the nodes' parameter declarations (``omni-humanoid params``).

Every default is written once, in a node's config dataclass
(:mod:`omni_humanoid_core.param_schema`); which node's block goes into which file is
:mod:`omni_humanoid_tools.node_registry`'s. The parameter files are generated from those
fields, each key with its description and range as a comment, so they are usable with
``--ros-args --params-file`` and can never disagree with the nodes.
``omni-humanoid params --check`` (and test_config_files.py) says whether the committed
files are current. :func:`check_node_params` checks a scenario's ``params`` and
``sweep --params`` against the same declarations.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from omni_humanoid_control.config import GoalConfig, LoopConfig
from omni_humanoid_core.param_schema import NodeConfig, ParameterError, ParamSpec, check_value
from omni_humanoid_tools.errors import ScenarioError
from omni_humanoid_tools.node_registry import NODES

COMMENT_WIDTH = 92
#: The node key of a scenario's ``params`` (or ``sweep --params``) that sets a parameter on
#: every node of the run that declares it.
ALL_NODES = "/**"


@dataclass(frozen=True)
class Block:
    """One ``node: ros__parameters:`` block: the fields of ``configs`` minus ``shared``'s."""

    node: str
    configs: tuple[type[NodeConfig], ...]
    shared: tuple[type[NodeConfig], ...] = ()

    def specs(self) -> list[ParamSpec]:
        """The block's parameters, in field order, without those of the shared block."""
        skip = {s.name for config in self.shared for s in config.specs()}
        seen: set[str] = set()
        specs = []
        for config in self.configs:
            for spec in config.specs():
                if spec.in_file and spec.name not in skip and spec.name not in seen:
                    seen.add(spec.name)
                    specs.append(spec)
        return specs


#: Every generated file, in file order, with its header.
HEADERS: dict[str, str] = {
    "cascade.yaml":
        "Parameters of the control nodes. The `/**` block is read by position_loop,\n"
        "velocity_loop, acceleration_loop and pid_baseline (the goal parameters by\n"
        "position_loop and pid_baseline), so the cascade and the baseline run with the\n"
        "same rates, limits and goal rules.",
    "observer.yaml": "Parameters of fusion_observer.",
    "sensors.yaml":
        "Default sensor noise: the encoders and imu nodes' defaults, so `ros2 run\n"
        "omni_humanoid imu` alone already gives noisy sensors. Set `noise_free: true` for\n"
        "exact sensors (quantisation remains). All noise is drawn from numpy Generators\n"
        "seeded by `seed` (docs/plant.md).",
    "plant.yaml": "Parameters of the plant (PyBullet physics; docs/plant.md).",
    "arm.yaml": "Parameters of arm_controller.",
    "recorder.yaml":
        "Parameters of the recorder (docs/recording.md); `output` is given per run.",
    "foxglove_bridge.yaml":
        "Parameters of foxglove_bridge, the live view (README \"View it live\"); it binds\n"
        "127.0.0.1 unless `host` says otherwise (docs/security.md).",
}
#: The configs of a file's ``/**`` block, which every node of that file reads; each
#: node's own block leaves their parameters out.
SHARED: dict[str, tuple[type[NodeConfig], ...]] = {"cascade.yaml": (LoopConfig, GoalConfig)}


def _param_files() -> dict[str, tuple[str, tuple[Block, ...]]]:
    """Each file's header and blocks: its ``/**`` block, then its nodes' (node_registry)."""
    files = {}
    for name, header in HEADERS.items():
        shared = SHARED.get(name, ())
        blocks = [Block(ALL_NODES, shared)] if shared else []
        blocks += [Block(node, (info.config,), shared)
                   for node, info in NODES.items() if info.param_file == name]
        files[name] = (header, tuple(blocks))
    return files


#: Every generated file: its header and its blocks.
PARAM_FILES: dict[str, tuple[str, tuple[Block, ...]]] = _param_files()


def _value(value: Any) -> str:
    if isinstance(value, tuple):
        return yaml.safe_dump(list(value), default_flow_style=True, width=10_000).strip()
    text: str = yaml.safe_dump([value], default_flow_style=True, width=10_000).strip()
    return text[1:-1]


def _number(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


def _comment(spec: ParamSpec) -> str:
    text = spec.description.rstrip()
    text += "" if text.endswith(".") else "."
    if spec.low is not None and spec.high is not None:
        text += f" Range [{_number(spec.low)}, {_number(spec.high)}]."
    return text


def render(header: str, blocks: Sequence[Block]) -> str:
    """The text of one parameter file."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    lines += ["# Written by `omni-humanoid params` from the nodes' declarations: edit the",
              "# defaults there, not here (test_config_files.py checks this file is current)."]
    for block in blocks:
        lines += [f"{_value(block.node)}:", "  ros__parameters:"]
        for spec in block.specs():
            comment = textwrap.wrap(_comment(spec), COMMENT_WIDTH - 6)
            lines += [f"    # {c}" for c in comment]
            lines.append(f"    {spec.name}: {_value(spec.default)}")
    return "\n".join(lines) + "\n"


def rendered_files() -> dict[str, str]:
    """File name -> text of every generated parameter file."""
    return {name: render(header, blocks) for name, (header, blocks) in PARAM_FILES.items()}


def write_param_files(out_dir: Path) -> list[Path]:
    """Write every parameter file into ``out_dir``; returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in rendered_files().items():
        path = out_dir / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def stale_param_files(config_dir: Path) -> list[str]:
    """The generated files that are missing from ``config_dir`` or differ from it."""
    return [name for name, text in rendered_files().items()
            if not (config_dir / name).is_file()
            or (config_dir / name).read_text(encoding="utf-8") != text]


#: ``use_sim_time``, which every node takes from rclpy rather than from its config.
USE_SIM_TIME = ParamSpec("use_sim_time", True, "rclpy's sim time switch")


def declared_specs() -> dict[str, dict[str, ParamSpec]]:
    """Every node's parameters by name, from the config dataclasses behind config/*.yaml."""
    specs: dict[str, dict[str, ParamSpec]] = {}
    for _header, blocks in PARAM_FILES.values():
        for block in blocks:
            if block.node != ALL_NODES:
                named = specs.setdefault(block.node, {USE_SIM_TIME.name: USE_SIM_TIME})
                for config in block.configs:
                    named.update((spec.name, spec) for spec in config.specs())
    return specs


def declared_parameters() -> dict[str, set[str]]:
    """Every node's parameter names, from the config dataclasses behind config/*.yaml."""
    return {node: set(specs) for node, specs in declared_specs().items()}


def check_param_value(spec: ParamSpec, value: Any) -> None:
    """What the node would refuse at start-up: the type and range of ``spec``.

    Raises:
        ParameterError: naming the parameter (a list for a list parameter, numbers or
            strings as its default holds; a string for a string parameter).
    """
    default = spec.default
    if isinstance(default, list | tuple):
        strings = bool(default) and all(isinstance(d, str) for d in default)
        if not isinstance(value, list | tuple) or not all(
                isinstance(v, str) if strings else
                isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            kind = "strings" if strings else "numbers"
            raise ParameterError(f"parameter {spec.name!r} must be a list of {kind}, "
                                 f"got {value!r}")
    elif isinstance(default, str) and not isinstance(value, str):
        raise ParameterError(f"parameter {spec.name!r} must be a string, got {value!r}")
    try:
        check_value(spec, value)
    except OverflowError:
        raise ParameterError(f"parameter {spec.name!r} must be finite, got an integer of "
                             f"{len(str(value))} digits") from None


def check_node_params(data: Any, where: str) -> dict[str, dict[str, Any]]:
    """Check that ``data``, ``{node or "/**": {param: value}}``, names only existing nodes
    and parameters (a node ignores a misspelt one without a word), each of the type and in
    the range the node declares (:func:`check_param_value`); return a copy.

    Raises:
        ScenarioError: not that shape, an unknown node, a parameter the node (for
            ``/**``: any node) does not declare, or a value it would refuse; one line
            starting with ``where``.
    """
    if not isinstance(data, dict) or not all(
            isinstance(k, str) and isinstance(v, dict) for k, v in data.items()):
        raise ScenarioError(f"{where}: expected {{node: {{param: value}}}}")
    declared = declared_specs()
    every = set().union(*declared.values())
    for node, params in data.items():
        if node != ALL_NODES and node not in declared:
            raise ScenarioError(f"{where}: unknown node {node!r} (known: "
                                f"{', '.join([ALL_NODES, *sorted(declared)])})")
        unknown = sorted(str(k) for k in params if k not in declared.get(node, every))
        if unknown:
            raise ScenarioError(f"{where}: {node} has no parameter {unknown[0]!r}")
        for name, value in params.items():
            owners = [node] if node != ALL_NODES else [n for n in declared if name in declared[n]]
            for owner in owners:
                try:
                    check_param_value(declared[owner][name], value)
                except ParameterError as exc:
                    raise ScenarioError(f"{where}: {node}: {exc}") from None
    return {node: dict(params) for node, params in data.items()}
