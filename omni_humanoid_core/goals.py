"""The goal queue of /goal_point, /goal_path, /goal_reached (docs/design.md#goals), pure Python.

Goals are points in the ``odom`` frame (metres). A bad goal is rejected with a reason and
leaves the queue exactly as it was; a path with one bad point is rejected whole.

The ordering rules live in :class:`GoalSequence`, which holds any items with ``x`` and
``y``: the position loop's :class:`GoalQueue` (validated goals) and the analysis, which
replays a recorded run with the same rules, both use it. :class:`GoalFollower` adds what
the controllers share: the goal to drive to (the current one, else the last one reached,
held), and eq (46)'s test of arrival.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Generic, Protocol, TypeVar

from numpy.typing import ArrayLike

from omni_humanoid_core.convergence import ConvergenceCriterion

WORLD_FRAME = "odom"
#: Two goal points closer than this are the same goal (m).
SAME_GOAL_M = 1e-6
#: A /goal_pose quaternion whose norm differs from 1 by more than this is rejected.
QUATERNION_NORM_TOLERANCE = 0.01


class GoalRejectedError(ValueError):
    """A goal that cannot be accepted; the message is the reason.

    Attributes:
        reason: the diagnostics key (``non_finite``, ``wrong_frame``, ``outside_workspace``,
            ``not_normalised``).
    """

    def __init__(self, message: str, reason: str = "rejected") -> None:
        super().__init__(message)
        self.reason = reason


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The heading (rad, in (-pi, pi]) of a unit quaternion (x, y, z, w) about ``odom``'s z.

    Raises:
        GoalRejectedError: a component is not finite (``non_finite``), or the norm
            differs from 1 by more than :data:`QUATERNION_NORM_TOLERANCE`
            (``not_normalised``).

    Example:
        >>> round(yaw_of_quaternion(0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)), 6)
        1.570796
    """
    q = (x, y, z, w)
    if not all(math.isfinite(v) for v in q):
        raise GoalRejectedError(f"orientation {q} has a non-finite component", "non_finite")
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise GoalRejectedError(
            f"orientation {q} has norm {norm:.4f}, not 1 within "
            f"{QUATERNION_NORM_TOLERANCE}", "not_normalised")
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned bounds of accepted goals in odom, metres."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def __post_init__(self) -> None:
        values = (self.x_min, self.x_max, self.y_min, self.y_max)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"workspace bounds must be finite, got {values}")
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError(f"workspace bounds are empty: {values}")

    def contains(self, x: float, y: float) -> bool:
        """True if (x, y) lies within the bounds (inclusive)."""
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max


@dataclass(frozen=True)
class Goal:
    """One goal point in odom, metres; ``passing``: a waypoint of a /goal_path to pass
    without stopping (``pass_waypoints``), else the robot stops there; ``yaw``: the
    heading (rad) a /goal_pose asks for, None for the points of /goal_point and
    /goal_path (the held heading)."""

    x: float
    y: float
    passing: bool = False
    yaw: float | None = field(default=None, repr=False)


class Located(Protocol):
    """Anything with a point in odom (m)."""

    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...


T = TypeVar("T", bound=Located)


class GoalSequence(Generic[T]):
    """The queue's rules: FIFO; a path replaces the queue; a reached goal leaves it.

    Example:
        >>> seq = GoalSequence[Goal]()
        >>> seq.append(Goal(1.0, 0.0)); seq.append(Goal(2.0, 0.0))
        >>> seq.pop(near=(2.0, 0.0)), seq.pending
        (Goal(x=2.0, y=0.0, passing=False), (Goal(x=1.0, y=0.0, passing=False),))
        >>> seq.replace([Goal(0.0, 3.0)])
        (Goal(x=1.0, y=0.0, passing=False),)
    """

    def __init__(self) -> None:
        self._items: deque[T] = deque()

    def __len__(self) -> int:
        return len(self._items)

    @property
    def current(self) -> T | None:
        """The goal being driven to, or None when the queue is empty."""
        return self._items[0] if self._items else None

    @property
    def pending(self) -> tuple[T, ...]:
        """Every queued goal, current first."""
        return tuple(self._items)

    def append(self, item: T) -> None:
        """Queue one goal behind the others (/goal_point)."""
        self._items.append(item)

    def replace(self, items: Iterable[T]) -> tuple[T, ...]:
        """Replace the queue (/goal_path; empty: cancel); returns the goals dropped."""
        dropped = tuple(self._items)
        self._items = deque(items)
        return dropped

    def pop(self, near: tuple[float, float] | None = None) -> T:
        """Remove a reached goal: the first one at ``near`` (m) if given and queued, else
        the current one.

        Raises:
            IndexError: the queue is empty.
        """
        if not self._items:
            raise IndexError("no goal to mark reached")
        if near is not None:
            for item in self._items:
                if math.hypot(item.x - near[0], item.y - near[1]) < SAME_GOAL_M:
                    self._items.remove(item)
                    return item
        return self._items.popleft()


class GoalQueue:
    """FIFO of validated goals, with :class:`GoalSequence`'s rules.

    Args:
        workspace: the accepted bounds.
    """

    def __init__(self, workspace: Workspace) -> None:
        self._workspace = workspace
        self._goals = GoalSequence[Goal]()

    def __len__(self) -> int:
        return len(self._goals)

    @property
    def current(self) -> Goal | None:
        """The goal being driven to, or None when the queue is empty."""
        return self._goals.current

    @property
    def pending(self) -> tuple[Goal, ...]:
        """Every queued goal, current first."""
        return self._goals.pending

    def validate(self, x: float, y: float, frame_id: str) -> Goal:
        """Check one point; raises GoalRejectedError with the reason."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise GoalRejectedError(f"goal ({x}, {y}) has a non-finite coordinate",
                                    "non_finite")
        if frame_id != WORLD_FRAME:
            raise GoalRejectedError(
                f"goal frame is {frame_id!r}; only {WORLD_FRAME!r} is accepted", "wrong_frame")
        if not self._workspace.contains(x, y):
            w = self._workspace
            raise GoalRejectedError(
                f"goal ({x:.3f}, {y:.3f}) is outside the workspace "
                f"x [{w.x_min}, {w.x_max}], y [{w.y_min}, {w.y_max}]", "outside_workspace")
        return Goal(float(x), float(y))

    def append(self, x: float, y: float, frame_id: str) -> Goal:
        """Validate and append one goal (/goal_point)."""
        goal = self.validate(x, y, frame_id)
        self._goals.append(goal)
        return goal

    def replace(self, points: Iterable[tuple[float, float, str]], *,
                pass_waypoints: bool = False) -> tuple[Goal, ...]:
        """Replace the queue by a path (/goal_path); an empty path cancels every goal.

        Every point is validated before anything changes: one bad point rejects the path.
        With ``pass_waypoints`` every point but the last is passed without stopping.
        """
        goals = tuple(self.validate(x, y, frame) for x, y, frame in points)
        if pass_waypoints:
            goals = tuple(Goal(g.x, g.y, passing=k < len(goals) - 1)
                          for k, g in enumerate(goals))
        self._goals.replace(goals)
        return goals

    def replace_with(self, goals: Iterable[Goal]) -> None:
        """Replace the queue by goals already validated (a /goal_pose)."""
        self._goals.replace(goals)

    def pop_reached(self) -> Goal:
        """Remove and return the current goal once it is reached."""
        return self._goals.pop()


class GoalFollower:
    """The goal a controller drives to, and when it counts as reached (eq 46).

    After the last goal the controller holds it (position regulation) until a new goal
    or a cancel; after a cancel it has no target and keeps station.

    Args:
        workspace: the accepted goal bounds.
        criterion: eq (46)'s test on the estimated position.
    """

    def __init__(self, workspace: Workspace, criterion: ConvergenceCriterion) -> None:
        self.queue = GoalQueue(workspace)
        self.criterion = criterion
        #: The last goal reached, held until a new goal or a cancel.
        self.hold: Goal | None = None
        #: Counts the replaced routes (each accepted path, empty or not).
        self.route_id = 0

    def target(self) -> Goal | None:
        """The goal to drive to: the current one, else the held last goal."""
        return self.queue.current or self.hold

    def check_reached(self, position_xy: ArrayLike, *, passed: bool = False) -> Goal | None:
        """Pop and return the current goal if ``position_xy`` (m) meets the criterion, or,
        with ``passed``, if it is a waypoint to pass (its reference has passed it)."""
        goal = self.queue.current
        if goal is None:
            return None
        if not (passed and goal.passing) and not self.criterion.converged(
                (goal.x, goal.y), position_xy):
            return None
        self.queue.pop_reached()
        self.hold = goal
        return goal

    @property
    def next_goal(self) -> Goal | None:
        """The goal after the current one, if any."""
        pending = self.queue.pending
        return pending[1] if len(pending) > 1 else None

    def replace(self, points: Iterable[tuple[float, float, str]], *,
                pass_waypoints: bool = False) -> tuple[Goal, ...]:
        """A new path (validated whole); an empty one cancels and releases the hold."""
        goals = self.queue.replace(points, pass_waypoints=pass_waypoints)
        self.route_id += 1
        if not goals:
            self.hold = None
        return goals

    def replace_with_pose(self, x: float, y: float, quaternion: tuple[float, float, float,
                                                                        float],
                          frame_id: str) -> Goal:
        """A /goal_pose: the queue replaced by one goal with a heading (the quaternion's
        yaw, :func:`yaw_of_quaternion`); GoalRejectedError, queue unchanged, if bad."""
        goal = self.queue.validate(x, y, frame_id)
        goal = Goal(goal.x, goal.y, yaw=yaw_of_quaternion(*quaternion))
        self.queue.replace_with((goal,))
        self.route_id += 1
        return goal
