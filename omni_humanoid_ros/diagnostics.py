"""/diagnostics messages, built one way for every node (diagnostic_msgs/DiagnosticArray).

Each node publishes one status named after itself; the values are strings, as
diagnostic_msgs requires, with their units in the key (``achieved_rate_hz``).
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

HARDWARE_ID = "omni_humanoid"


class Level(IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


def diagnostic_array(name: str, level: Level, message: str, values: Mapping[str, str],
                     stamp: Time, *, hardware_id: str = HARDWARE_ID) -> DiagnosticArray:
    """A DiagnosticArray holding one status of ``name`` with ``values`` as key/value pairs."""
    status = DiagnosticStatus(
        name=name, hardware_id=hardware_id, level=bytes([int(level)]), message=message,
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


def number(value: float, fmt: str = ".3f") -> str:
    """A diagnostic value of a float: ``nan`` stays ``nan``."""
    return "nan" if value != value else f"{value:{fmt}}"
