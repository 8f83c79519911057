"""Per-axis limits shared by every base controller: the cascade and the PID baseline.

Both controllers are compared on the same limits, so neither owns them. How a limit is
applied is itself a departure from the paper, whose Table 1 has no limits: ``scale``
(the default) keeps the vector's direction, ``clip`` saturates each axis on its own, and
``none`` applies no limit at all (Table 1 as printed; docs/ablation.md).

The limits are the base's: they bound motion along ``base_link``'s axes. A vector in
``odom`` is limited through :meth:`AxisLimits.apply_at_heading`, in the body frame at the
robot's yaw, which is also the frame the reference (``core.reference``) and ``analyze``'s
time-optimal bound use. Limited per ``odom`` axis instead, a robot at 45 deg would be
held to 0.4 m/s along odom x while the reference planned 0.57 m/s there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.kinematics import rotate_body_to_world, rotate_world_to_body


class LimitMode(Enum):
    """How a per-axis limit is applied to a vector."""

    SCALE = "scale"  # one factor for the whole vector: the direction is kept
    CLIP = "clip"  # each axis saturated on its own: the direction bends
    NONE = "none"  # no limit (Table 1 as printed)


@dataclass(frozen=True)
class AxisLimits:
    """Per-axis limits on (x, y, yaw): velocity (m/s, m/s, rad/s), acceleration (/s).

    ``mode``: how :meth:`apply` limits a vector (:class:`LimitMode`).
    """

    max_velocity: tuple[float, float, float]
    max_acceleration: tuple[float, float, float]
    mode: LimitMode = LimitMode.SCALE

    def __post_init__(self) -> None:
        for name in ("max_velocity", "max_acceleration"):
            values = getattr(self, name)
            if len(values) != 3 or not all(math.isfinite(v) and v > 0.0 for v in values):
                raise ValueError(f"{name} must be three positive finite limits, got {values}")

    def apply(self, vector: ArrayLike, max_abs: ArrayLike) -> FloatArray:
        """``vector`` limited to ``|vector_i| <= max_abs_i`` the way ``mode`` says.

        Example:
            >>> limits = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0), LimitMode.CLIP)
            >>> limits.apply([0.8, 0.2, 0.0], limits.max_velocity).tolist()
            [0.4, 0.2, 0.0]
        """
        if self.mode is LimitMode.SCALE:
            return scale_to_limits(vector, max_abs)
        v = np.array(vector, dtype=np.float64)
        if self.mode is LimitMode.CLIP:
            bound = np.asarray(max_abs, dtype=np.float64)
            return np.asarray(np.clip(v, -bound, bound), dtype=np.float64)
        return v

    def apply_at_heading(self, vector_world: ArrayLike, max_abs: ArrayLike, yaw: float
                         ) -> FloatArray:
        """An ``odom`` vector (x, y, yaw) limited along the body axes of a robot at
        ``yaw`` (rad): rotated into ``base_link``, :meth:`apply`, rotated back.

        Example:
            >>> limits = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
            >>> v = limits.apply_at_heading([0.5, 0.0, 0.0], limits.max_velocity,
            ...                             math.pi / 4)
            >>> v.round(3).tolist()[0]  # 0.354 m/s along each body axis: within 0.4
            0.5
            >>> limits.apply([0.5, 0.0, 0.0], limits.max_velocity).round(3).tolist()
            [0.4, 0.0, 0.0]
        """
        body = self.apply(rotate_world_to_body(vector_world, yaw), max_abs)
        return rotate_body_to_world(body, yaw)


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
