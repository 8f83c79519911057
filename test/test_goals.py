"""Goal queue: append, replace, cancel, and rejection that leaves the queue intact."""

from __future__ import annotations

import math

import pytest

from omni_humanoid_control.core.goals import Goal, GoalQueue, GoalRejectedError, Workspace

WS = Workspace(-5.0, 5.0, -5.0, 5.0)


def test_append_and_pop_in_order() -> None:
    q = GoalQueue(WS)
    q.append(1.0, 0.5, "odom")
    q.append(2.0, 2.0, "odom")
    assert q.current == Goal(1.0, 0.5)
    assert q.pop_reached() == Goal(1.0, 0.5)
    assert q.current == Goal(2.0, 2.0)
    assert len(q) == 1


@pytest.mark.parametrize(
    ("x", "y", "frame", "reason"),
    [
        (math.nan, 0.0, "odom", "non-finite"),
        (0.0, math.inf, "odom", "non-finite"),
        (1.0, 1.0, "base_link", "frame"),
        (9.0, 0.0, "odom", "outside the workspace"),
    ],
)
def test_bad_goal_rejected_and_queue_intact(x: float, y: float, frame: str, reason: str) -> None:
    q = GoalQueue(WS)
    q.append(1.0, 1.0, "odom")
    with pytest.raises(GoalRejectedError, match=reason):
        q.append(x, y, frame)
    assert q.pending == (Goal(1.0, 1.0),)


def test_path_with_one_bad_point_rejected_whole() -> None:
    q = GoalQueue(WS)
    q.append(1.0, 1.0, "odom")
    with pytest.raises(GoalRejectedError, match="outside"):
        q.replace([(0.5, 0.5, "odom"), (50.0, 0.0, "odom")])
    assert q.pending == (Goal(1.0, 1.0),)


def test_path_replaces_and_empty_path_cancels() -> None:
    q = GoalQueue(WS)
    q.append(1.0, 1.0, "odom")
    q.replace([(0.5, 0.5, "odom"), (-1.0, 1.0, "odom")])
    assert q.pending == (Goal(0.5, 0.5), Goal(-1.0, 1.0))
    q.replace([])
    assert q.current is None
    with pytest.raises(IndexError):
        q.pop_reached()


def test_empty_workspace_rejected() -> None:
    with pytest.raises(ValueError, match="empty"):
        Workspace(1.0, 1.0, 0.0, 1.0)
