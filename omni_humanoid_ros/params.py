"""Declaring node parameters once, with descriptions and ranges (rclpy side).

Each node lists its parameters as :class:`ParamSpec` entries and calls
:func:`declare_params`, which declares every one with a ``ParameterDescriptor``
(description and valid range), reads the values and checks them, so an invalid value
stops the node at start-up with a clear message rather than a NaN later.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node


class ParameterError(ValueError):
    """An invalid parameter value, named in the message."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default, description, and optional inclusive range.

    ``default`` fixes the type (bool, int, float, str, or a list of float/str).
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=spec.description)
    if spec.low is not None and spec.high is not None:
        if isinstance(spec.default, bool):
            pass
        elif isinstance(spec.default, int):
            descriptor.integer_range = [
                IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=0)
            ]
        elif isinstance(spec.default, float):
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
            ]
    return descriptor


def declare_params(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` (unless already declared) and return checked values.

    ``use_sim_time`` is declared by rclpy itself and defaults to true through
    :func:`omni_humanoid_ros.node_main.run_node`. Raises ParameterError naming the
    parameter for out-of-range values, wrong types, or non-finite floats.
    """
    values: dict[str, Any] = {}
    for spec in specs:
        if not node.has_parameter(spec.name):
            node.declare_parameter(spec.name, spec.default, _descriptor(spec))
        value = node.get_parameter(spec.name).value
        values[spec.name] = _check(spec, value)
    return values


def _check(spec: ParamSpec, value: Any) -> Any:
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
        return list(value)
    return value
