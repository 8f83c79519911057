"""The goal queue behind /goal_point, /goal_path and /goal_reached (DESIGN.md), pure Python.

Goals are points in the ``odom`` frame (metres). A bad goal is rejected with a reason and
leaves the queue exactly as it was; a path with one bad point is rejected whole.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

WORLD_FRAME = "odom"


class GoalRejectedError(ValueError):
    """A goal that cannot be accepted; the message is the reason."""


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
    """One goal point in odom, metres."""

    x: float
    y: float


class GoalQueue:
    """FIFO of goals with validation.

    Args:
        workspace: the accepted bounds.
    """

    def __init__(self, workspace: Workspace) -> None:
        self._workspace = workspace
        self._goals: deque[Goal] = deque()

    def __len__(self) -> int:
        return len(self._goals)

    @property
    def current(self) -> Goal | None:
        """The goal being driven to, or None when the queue is empty."""
        return self._goals[0] if self._goals else None

    @property
    def pending(self) -> tuple[Goal, ...]:
        """Every queued goal, current first."""
        return tuple(self._goals)

    def validate(self, x: float, y: float, frame_id: str) -> Goal:
        """Check one point; raises GoalRejectedError with the reason."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise GoalRejectedError(f"goal ({x}, {y}) has a non-finite coordinate")
        if frame_id != WORLD_FRAME:
            raise GoalRejectedError(
                f"goal frame is {frame_id!r}; only {WORLD_FRAME!r} is accepted")
        if not self._workspace.contains(x, y):
            w = self._workspace
            raise GoalRejectedError(
                f"goal ({x:.3f}, {y:.3f}) is outside the workspace "
                f"x [{w.x_min}, {w.x_max}], y [{w.y_min}, {w.y_max}]")
        return Goal(float(x), float(y))

    def append(self, x: float, y: float, frame_id: str) -> Goal:
        """Validate and append one goal (/goal_point)."""
        goal = self.validate(x, y, frame_id)
        self._goals.append(goal)
        return goal

    def replace(self, points: Iterable[tuple[float, float, str]]) -> tuple[Goal, ...]:
        """Replace the queue by a path (/goal_path); an empty path cancels every goal.

        Every point is validated before anything changes: one bad point rejects the path.
        """
        goals = [self.validate(x, y, frame) for x, y, frame in points]
        self._goals = deque(goals)
        return tuple(goals)

    def pop_reached(self) -> Goal:
        """Remove and return the current goal once it is reached."""
        if not self._goals:
            raise IndexError("no goal to mark reached")
        return self._goals.popleft()
