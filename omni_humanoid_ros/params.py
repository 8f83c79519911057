"""A node's config declared as ROS parameters (the rclpy side of ``core.param_schema``).

:func:`declare_config` declares every field of a config dataclass
(:class:`~omni_humanoid_core.param_schema.NodeConfig`) on the node with a
``ParameterDescriptor`` (description and range), reads the values, checks them and
builds the config; an invalid value stops the node at start-up with a
:class:`~omni_humanoid_core.param_schema.ParameterError` naming the parameter.
"""

from __future__ import annotations

from typing import Any, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from omni_humanoid_core.param_schema import NodeConfig, ParameterError, ParamSpec, check_value

C = TypeVar("C", bound=NodeConfig)


def declare_config(config_cls: type[C], node: Node) -> C:
    """Declare every parameter of ``config_cls`` on ``node`` (unless already declared) and
    build the config from the node's values.

    ``use_sim_time`` is declared by rclpy itself and defaults to true through
    :func:`omni_humanoid_ros.node_main.run_node`.

    Raises:
        ParameterError: naming the parameter, for out-of-range values, wrong types (an
            integer given for a float says to add a decimal point), non-finite floats, or
            a value the config's own checks refuse.
    """
    values: dict[str, Any] = {}
    for spec in config_cls.specs():
        if not node.has_parameter(spec.name):
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            try:
                node.declare_parameter(spec.name, default, _descriptor(spec))
            except InvalidParameterTypeException as exc:
                integer_given = "of type 'INTEGER'" in str(exc)
                hint = (" (a float parameter: give it a decimal point, as in 5.0)"
                        if isinstance(spec.default, float) and integer_given else "")
                raise ParameterError(f"parameter {spec.name!r}: {exc}{hint}") from exc
            except InvalidParameterValueException as exc:  # outside the descriptor's range
                raise ParameterError(f"parameter {spec.name!r}: {exc}") from exc
        values[spec.name] = check_value(spec, node.get_parameter(spec.name).value)
    return config_cls.from_params(values)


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
