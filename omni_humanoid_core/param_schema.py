"""Node parameters, declared once: a frozen config dataclass per node (no ROS here).

Each node's parameters are the fields of one ``@dataclass(frozen=True, kw_only=True)``
subclass of :class:`NodeConfig`. A field made with :func:`param` carries its default,
description and valid range, so every default is written exactly once, in that field::

    @dataclass(frozen=True, kw_only=True)
    class VelocityLoopConfig(LoopConfig):
        horizon_s: float = param(0.15, "tau_velocity of feedback 2 (s).", 0.005, 5.0)

:meth:`NodeConfig.specs` lists the fields as :class:`ParamSpec`; a node declares them as
ROS parameters with ``omni_humanoid_ros.params.declare_config``, which checks each value
(:func:`check_value`) and builds the config (:meth:`NodeConfig.from_params`): an invalid
value stops the node at start-up with a message naming the parameter, not a NaN later.
List parameters are tuples in the config. ``omni-humanoid params`` writes
``config/*.yaml`` from the same fields.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Self, TypeVar, cast

T = TypeVar("T")


class ParameterError(ValueError):
    """An invalid parameter value, named in the message."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, description, and optional inclusive range.

    ``default`` fixes the type (bool, int, float, str, or a tuple of float/str).
    ``in_file`` is false for parameters that are left to the command line (paths,
    per-run values) and so are not written into ``config/*.yaml``.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    in_file: bool = True


_META = "omni_humanoid_param"


def param(default: T, description: str, low: float | None = None, high: float | None = None,
          *, in_file: bool = True) -> T:
    """A config field that is also a ROS parameter (module docstring)."""
    info = {"description": description, "low": low, "high": high, "in_file": in_file}
    return cast(T, dataclasses.field(default=default, metadata={_META: info}))


@dataclass(frozen=True, kw_only=True)
class NodeConfig:
    """Base of every node's config; subclasses add :func:`param` fields."""

    @classmethod
    def specs(cls) -> tuple[ParamSpec, ...]:
        """Every parameter of the config, in field order."""
        return tuple(
            ParamSpec(f.name, f.default, **f.metadata[_META])
            for f in dataclasses.fields(cls) if _META in f.metadata
        )

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> Self:
        """Build from checked parameter values; ParameterError for invalid ones.

        Missing names take their defaults; list values become tuples.
        """
        names = {s.name for s in cls.specs()}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ParameterError(f"{cls.__name__} has no parameters {unknown}")
        kwargs = {k: tuple(v) if isinstance(v, list | tuple) else v for k, v in values.items()}
        try:
            return cls(**kwargs)
        except ParameterError:
            raise
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc


def check_value(spec: ParamSpec, value: Any) -> Any:
    """``value`` checked against ``spec``'s type and range; ParameterError naming it."""
    if isinstance(spec.default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f"parameter {spec.name!r} must be a bool, got {value!r}")
        return value
    if isinstance(spec.default, float | int):
        if isinstance(value, bool) or not isinstance(value, float | int):
            raise ParameterError(f"parameter {spec.name!r} must be a number, got {value!r}")
        if isinstance(spec.default, float):
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(f"parameter {spec.name!r} must be finite, got {value}")
        if spec.low is not None and value < spec.low:
            raise ParameterError(f"parameter {spec.name!r}={value} is below {spec.low}")
        if spec.high is not None and value > spec.high:
            raise ParameterError(f"parameter {spec.name!r}={value} is above {spec.high}")
        return value
    if isinstance(spec.default, list | tuple):
        return tuple(value)
    return value


@dataclass(frozen=True, kw_only=True)
class RobotConfigParam(NodeConfig):
    """The ``robot_config`` parameter every node that needs the robot's dimensions takes."""

    robot_config: str = param("", "Path of robot.yaml; empty for the installed one.",
                              in_file=False)


@dataclass(frozen=True, kw_only=True)
class LockstepParam(NodeConfig):
    """The ``lockstep`` parameter of every node of the control chain (docs/lockstep.md)."""

    lockstep: bool = param(
        False, "Lockstep: a tick waits for every input it uses (by stamp, no time limit), and "
        "the sensor and command streams are reliable and transient local (docs/lockstep.md).",
        in_file=False)
