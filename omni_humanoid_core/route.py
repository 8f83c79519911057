"""Where the position loop drives: the goal or a held station, and the goal's segment.

The paper's route is a chain of straight segments between goal points (Figs. 10-13).
:class:`RouteTracker` turns "the current goal, or none" into the point to drive to and
the start of the straight segment it lies on, which the cross-track term of
``position_loop.PositionLoop`` keeps the robot on:

* with a goal, the segment starts at the previous goal driven to, or at the position
  where the first goal was taken up;
* with no goal (at start, or after a cancel) the robot keeps station at the position it
  had when the goal went away; there is no segment;
* when the route is replaced while the robot moves (a new /goal_path pre-empts it, or an
  empty one cancels it), the robot first brakes: the tracker says so until the speed is
  below ``rest_speed_m_s``, and then keeps station where the robot came to rest, or
  starts the new route's first segment from there. It never drives back to where the
  route was replaced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, finite_vector
from omni_humanoid_core.goals import Goal
from omni_humanoid_core.kinematics import wrap_angle

#: A heading error beyond this is worth a warning (rad): the loops hold the heading.
HEADING_WARNING_RAD = math.radians(5.0)


@dataclass(frozen=True)
class DriveTarget:
    """What the position loop drives to.

    Attributes:
        goal_xy: (2,) the goal's point, or the station kept, m in odom.
        segment_start: (2,) where the goal's straight segment began, m; None when keeping
            station.
        braking: brake to rest (the route was replaced while moving): the velocity
            reference is zero, ``goal_xy`` is the position.
    """

    goal_xy: FloatArray
    segment_start: FloatArray | None
    braking: bool = False


class RouteTracker:
    """Station keeping without a goal, the start of each goal's segment, and braking when
    the route is replaced (module docstring).

    Args:
        rest_speed_m_s: below this speed a braking robot is at rest.

    Example:
        >>> route = RouteTracker()
        >>> route.update(None, [0.5, 0.0]).goal_xy.tolist()  # no goal: keep station
        [0.5, 0.0]
        >>> first = Goal(1.0, 0.0)
        >>> route.update(first, [0.5, 0.0]).segment_start.tolist()
        [0.5, 0.0]
        >>> route.update(Goal(1.0, 1.0), [1.0, 0.0]).segment_start.tolist()
        [1.0, 0.0]
        >>> route.update(None, [1.0, 0.3], [0.0, 0.4], route_id=1).braking  # cancelled
        True
        >>> route.update(None, [1.0, 0.4], [0.0, 0.01], route_id=1).goal_xy.tolist()
        [1.0, 0.4]
    """

    def __init__(self, rest_speed_m_s: float = 0.02) -> None:
        if not rest_speed_m_s > 0.0:
            raise ValueError(f"rest_speed_m_s must be positive, got {rest_speed_m_s}")
        self.rest_speed_m_s = rest_speed_m_s
        self._station: FloatArray | None = None
        self._segment: tuple[Goal, FloatArray] | None = None
        self._route_id = 0
        self._braking = False

    def update(self, target: Goal | None, position_xy: ArrayLike,
               velocity_xy: ArrayLike = (0.0, 0.0), route_id: int = 0) -> DriveTarget:
        """The drive target for ``target`` (the goal follower's) at ``position_xy`` (m),
        moving at ``velocity_xy`` (m/s); ``route_id`` changes when the route is replaced
        (``GoalFollower.route_id``)."""
        position = finite_vector(position_xy, 2, "position_xy")
        speed = float(np.hypot(*finite_vector(velocity_xy, 2, "velocity_xy")))
        if route_id != self._route_id:
            self._route_id = route_id
            self._braking = speed >= self.rest_speed_m_s
            self._station, self._segment = None, None
        if self._braking:
            if speed >= self.rest_speed_m_s:
                return DriveTarget(position.copy(), None, braking=True)
            self._braking = False
            self._station = position.copy()  # at rest: here, not where the route changed
            if target is not None:
                self._segment = (target, position.copy())
        if target is None:
            if self._station is None:
                self._station = position.copy()
            return DriveTarget(self._station, None)
        self._station = None
        if self._segment is None or self._segment[0] is not target:
            previous = self._segment[0] if self._segment is not None else None
            begin = (np.array([previous.x, previous.y]) if previous is not None
                     else position.copy())
            self._segment = (target, begin)
        return DriveTarget(np.array([target.x, target.y]), self._segment[1])


def heading_warning(heading_error_rad: float) -> str | None:
    """A warning text when the heading error exceeds :data:`HEADING_WARNING_RAD`."""
    error = wrap_angle(heading_error_rad)
    if abs(error) <= HEADING_WARNING_RAD:
        return None
    return f"heading error {math.degrees(error):.1f} deg"
