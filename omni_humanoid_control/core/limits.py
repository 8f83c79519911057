"""Per-axis limits shared by every base controller: the cascade and the PID baseline.

Both controllers are compared on the same limits, so neither owns them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_control.core.checks import FloatArray


@dataclass(frozen=True)
class AxisLimits:
    """Per-axis limits on (x, y, yaw): velocity (m/s, m/s, rad/s), acceleration (/s)."""

    max_velocity: tuple[float, float, float]
    max_acceleration: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name in ("max_velocity", "max_acceleration"):
            values = getattr(self, name)
            if len(values) != 3 or not all(math.isfinite(v) and v > 0.0 for v in values):
                raise ValueError(f"{name} must be three positive finite limits, got {values}")


def scale_to_limits(vector: ArrayLike, max_abs: ArrayLike) -> FloatArray:
    """Scale ``vector`` uniformly so that every ``|vector_i| <= max_abs_i``.

    A uniform scale keeps the direction, so a limited velocity still points along the
    straight segment to the goal (per-axis clipping would bend the path).

    Example:
        >>> scale_to_limits([0.8, 0.2, 0.0], [0.4, 0.4, 1.0]).tolist()
        [0.4, 0.1, 0.0]
    """
    v = np.asarray(vector, dtype=np.float64)
    limits = np.asarray(max_abs, dtype=np.float64)
    ratios = np.abs(v) / limits
    worst = float(np.max(ratios)) if ratios.size else 0.0
    return v / worst if worst > 1.0 else v.copy()
