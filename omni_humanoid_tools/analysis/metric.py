"""A row of the metric tables (:class:`Metric`), the reductions rows share, a value as text.

Every number of ``metrics.json`` is a :class:`Metric` of one of four tables: the run
(``metrics.RUN_METRICS``), each goal (``goal_metrics.GOAL_METRICS``), the observer's
error against ground truth (``observer_metrics.OBSERVER_METRICS``) and each loop's
timing (``loop_metrics.LOOP_METRICS``); :mod:`omni_humanoid_tools.analysis.metrics` says
how they are computed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

from omni_humanoid_core.checks import FloatArray

C = TypeVar("C")


@dataclass(frozen=True)
class Metric(Generic[C]):
    """One metric: its metrics.json key, unit, meaning and how it is computed.

    Attributes:
        key: the metrics.json key (its unit is in the name, e.g. ``final_error_m``).
        unit: the unit as printed (``""`` for counts, flags and names).
        meaning: one line for docs/recording.md.
        compute: the value from the level's context; None when it cannot be computed.
        label: the row label in ``omni-humanoid compare``; ``""`` keeps it out of the table.
        digits: decimals in that table.
    """

    key: str
    unit: str
    meaning: str
    compute: Callable[[C], Any]
    label: str = ""
    digits: int = 4


def rms(values: FloatArray) -> float | None:
    """The root mean square of ``values``; None for none."""
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else None


def largest(values: FloatArray) -> float | None:
    """The largest of ``values``; None for none."""
    return float(np.max(values)) if len(values) else None


def value_text(metric: Metric[Any], value: Any, *, digits: int | None = None,
               unit: bool = True) -> str:
    """A metric's value as text: ``n/a`` for None, with its unit unless ``unit`` is false."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        text = f"{value:.{metric.digits if digits is None else digits}f}"
    else:
        text = str(value)
    return f"{text} {metric.unit}" if unit and metric.unit else text


def by_key(table: Sequence[Metric[C]]) -> dict[str, Metric[C]]:
    """A table's metrics by their metrics.json key."""
    return {m.key: m for m in table}
