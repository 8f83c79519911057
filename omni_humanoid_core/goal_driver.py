"""Goal following, shared by the position loop and the PID baseline, pure Python.

At each tick, from the estimated pose and velocity, :meth:`GoalDriver.step`

1. holds the heading: the given one, or the yaw of the first pose seen;
2. pops the current goal if it is reached (eq (46), ``goals.GoalFollower``); with a
   reference, only once the reference has arrived (so the next plan starts from rest at
   the goal), and a waypoint to pass once its reference has passed it;
3. chooses what to drive to. With a route tracker (the cascade, ``route.RouteTracker``):
   the goal and the start of its segment, a station kept without a goal, and braking to
   rest when the route was replaced while moving. Without one (the PID baseline): the
   goal, or the held last goal, and a stop without either;
4. with a reference (``reference.ReferenceGenerator``, ``reference_trajectory``), plans
   to that point (a waypoint to pass with :func:`reference.waypoint_velocity`), and gives
   the reference's pose now as the target, its velocity ``lead_s`` ahead as the
   feed-forward, and the samples to publish on /cascade/reference.

The node turns the :class:`GoalStep` into its outputs; ``goal_interface`` wires the goal
topics to :meth:`GoalDriver.append` and :meth:`GoalDriver.replace` and announces
:attr:`GoalStep.reached` on /goal_reached.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, check_positive, finite_vector
from omni_humanoid_core.goals import Goal, GoalFollower
from omni_humanoid_core.kinematics import wrap_angle
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.reference import (
    ReferenceGenerator,
    ReferenceSamples,
    ReferenceState,
    waypoint_velocity,
)
from omni_humanoid_core.route import RouteTracker


class DriveMode(Enum):
    """What a controller does at one tick."""

    TRACK = "track"  # close the error to GoalStep.target
    BRAKE = "brake"  # the route was replaced while moving: zero velocity reference
    STOP = "stop"  # no goal to drive to and no station to keep: zero command


@dataclass(frozen=True)
class GoalStep:
    """One tick of :meth:`GoalDriver.step`.

    Attributes:
        mode: what the controller does (:class:`DriveMode`).
        target: (3,) the pose (m, m, rad in ``odom``) to close the error to: the goal (or
            station) at the held heading, or the reference's pose now; the estimated pose
            when braking or stopped.
        feed_forward: (3,) the reference's velocity ``lead_s`` ahead (m/s, m/s, rad/s in
            ``odom``); None without a reference or when not tracking.
        segment_start: (2,) where the goal's straight segment began (m), for the
            cascade's cross-track term; None without a route tracker or a goal.
        samples: the reference to publish (at rest at the pose when braking or
            stopped); None without a reference.
        reached: the goal reached at this tick, to announce; else None.
        heading_rad: the held heading (rad).
        heading_taken: True at the tick that took the first pose's yaw as the heading.
        converged: no queued goal is left and the robot is not braking.
    """

    mode: DriveMode
    target: FloatArray
    feed_forward: FloatArray | None
    segment_start: FloatArray | None
    samples: ReferenceSamples | None
    reached: Goal | None
    heading_rad: float
    heading_taken: bool
    converged: bool


class GoalDriver:
    """The goal queue, the route, the reference and arrival for one controller.

    Args:
        follower: the goal queue and eq (46)'s test of arrival.
        limits: the controller's per-axis limits (a waypoint's passing speed uses them).
        heading_rad: the heading to hold (rad); None: the yaw of the first pose seen.
        route: station keeping, segments and braking (the cascade); None: without a goal
            the controller stops (the PID baseline).
        reference: the time-optimal reference to follow; None: drive to the goal itself.
        sample_spacing_s: spacing of the published reference samples (s).
        sample_count: how many samples are published per tick, from the tick's time on.
        lead_s: the feed-forward is the reference's velocity this far ahead (s).
        waypoint_speed_fraction: share of the speed the limits allow along the bisector
            that a waypoint is passed with (``pass_waypoints``).
        pass_waypoints: a path's points but the last are passed without stopping.
        heading_tolerance_rad: a goal with a heading (/goal_pose) is reached only once
            the estimated yaw is also within this of it (rad).

    Raises:
        ValueError: for a non-positive ``sample_spacing_s``, a ``sample_count`` below 1,
            a negative ``lead_s`` or a ``waypoint_speed_fraction`` outside [0, 1].

    Example:
        >>> from omni_humanoid_core.convergence import ConvergenceCriterion
        >>> from omni_humanoid_core.goals import Workspace
        >>> follower = GoalFollower(Workspace(-5, 5, -5, 5), ConvergenceCriterion(0.0, 0.004))
        >>> driver = GoalDriver(follower, AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0)))
        >>> driver.step(0.0, [0.0, 0.0, 0.1], [0.0, 0.0, 0.0]).mode  # no goal yet
        <DriveMode.STOP: 'stop'>
        >>> driver.append(1.0, 0.0, "odom")
        Goal(x=1.0, y=0.0, passing=False)
        >>> driver.step(0.1, [0.5, 0.0, 0.1], [0.2, 0.0, 0.0]).target.tolist()
        [1.0, 0.0, 0.1]
        >>> driver.step(0.2, [0.999, 0.0, 0.1], [0.0, 0.0, 0.0]).reached
        Goal(x=1.0, y=0.0, passing=False)
    """

    def __init__(self, follower: GoalFollower, limits: AxisLimits, *,
                 heading_rad: float | None = None, route: RouteTracker | None = None,
                 reference: ReferenceGenerator | None = None, sample_spacing_s: float = 0.02,
                 sample_count: int = 1, lead_s: float = 0.0,
                 waypoint_speed_fraction: float = 0.5, pass_waypoints: bool = False,
                 heading_tolerance_rad: float = 0.035) -> None:
        check_positive(sample_spacing_s, "sample_spacing_s")
        check_positive(heading_tolerance_rad, "heading_tolerance_rad")
        if sample_count < 1:
            raise ValueError(f"sample_count must be at least 1, got {sample_count}")
        if not lead_s >= 0.0:
            raise ValueError(f"lead_s must be non-negative, got {lead_s}")
        if not 0.0 <= waypoint_speed_fraction <= 1.0:
            raise ValueError(
                f"waypoint_speed_fraction must be in [0, 1], got {waypoint_speed_fraction}")
        if heading_rad is not None and not math.isfinite(heading_rad):
            raise ValueError(f"heading_rad must be finite, got {heading_rad}")
        self.follower = follower
        self.limits = limits
        self.heading_rad = heading_rad
        self.route = route
        self.reference = reference
        self.sample_spacing_s = sample_spacing_s
        self.sample_count = sample_count
        self.lead_s = lead_s
        self.waypoint_speed_fraction = waypoint_speed_fraction
        self.pass_waypoints = pass_waypoints
        self.heading_tolerance_rad = heading_tolerance_rad

    # -- the goal topics ------------------------------------------------------------------
    def append(self, x: float, y: float, frame_id: str) -> Goal:
        """Queue one goal (/goal_point); GoalRejectedError with the reason if it is bad."""
        return self.follower.queue.append(x, y, frame_id)

    def replace(self, points: Iterable[tuple[float, float, str]]) -> tuple[Goal, ...]:
        """Replace the route (/goal_path; empty: cancel); GoalRejectedError, with the queue
        unchanged, if one point is bad. The caller brakes at once with :meth:`replaced`."""
        return self.follower.replace(points, pass_waypoints=self.pass_waypoints)

    def replace_with_pose(self, x: float, y: float,
                          quaternion: tuple[float, float, float, float], frame_id: str) -> Goal:
        """Replace the route by one goal with a heading (/goal_pose); GoalRejectedError,
        with the queue unchanged, if it is bad. Its heading is held from now on (also
        after a later cancel). The caller brakes at once with :meth:`replaced`."""
        goal = self.follower.replace_with_pose(x, y, quaternion, frame_id)
        self.heading_rad = goal.yaw
        return goal

    def cancel(self) -> None:
        """Drop every goal and the hold (a velocity command takes over): the next tick
        keeps station wherever the robot then is (``route.RouteTracker``)."""
        self.follower.replace(())
        self.reset()

    def hand_back(self, yaw: float) -> None:
        """The velocity commands ended at rest with the base at ``yaw`` (rad): keep station
        here at this heading (not where they took over) until the next goal."""
        if not math.isfinite(yaw):
            raise ValueError(f"yaw must be finite, got {yaw}")
        self.heading_rad = float(yaw)
        self.cancel()

    @property
    def queued(self) -> int:
        """How many goals are queued."""
        return len(self.follower.queue)

    # -- ticks ----------------------------------------------------------------------------
    def step(self, t_s: float, pose: ArrayLike, velocity: ArrayLike) -> GoalStep:
        """One tick at sim time ``t_s`` (s), from the estimated pose (3,) and velocity (3,)
        in ``odom`` (m, rad; m/s, rad/s): the steps of the module docstring.

        Raises:
            ValueError: for a pose or velocity that is not a finite (3,) vector.
        """
        pose_v = finite_vector(pose, 3, "pose")
        velocity_v = finite_vector(velocity, 3, "velocity")
        heading_taken = self.heading_rad is None
        if self.heading_rad is None:
            self.heading_rad = float(pose_v[2])
        reached = self._check_reached(pose_v, t_s)
        target = self.follower.target()
        heading = self.heading_rad if target is None or target.yaw is None else target.yaw
        segment_start = None
        if self.route is not None:
            drive = self.route.update(target, pose_v[:2], velocity_v[:2],
                                      self.follower.route_id)
            if drive.braking:
                return self._standing(DriveMode.BRAKE, pose_v, reached, heading_taken)
            goal_xy, segment_start = drive.goal_xy, drive.segment_start
        elif target is None:
            return self._standing(DriveMode.STOP, pose_v, reached, heading_taken)
        else:
            goal_xy = np.array([target.x, target.y])
        goal = np.array([goal_xy[0], goal_xy[1], heading])
        feed_forward, samples = None, None
        if self.reference is not None:
            now = self.reference.update(
                t_s, goal, pose_v, velocity_v, heading=heading,
                target_velocity=self._passing_velocity(pose_v[:2], heading),
                plan_yaw=target is not None and target.yaw is not None)
            goal = now.pose
            feed_forward = self.reference.sample(t_s + self.lead_s).velocity
            samples = ReferenceSamples(self.sample_spacing_s, tuple(
                self.reference.sample(t_s + k * self.sample_spacing_s)
                for k in range(self.sample_count)))
        return GoalStep(DriveMode.TRACK, goal, feed_forward, segment_start, samples, reached,
                        heading, heading_taken, converged=self.follower.queue.current is None)

    def replaced(self, pose: ArrayLike, velocity: ArrayLike) -> bool:
        """After a route was replaced (:meth:`replace`): True if the robot, at the estimated
        pose and velocity (3,), must brake now, before the next tick; the reference is then
        forgotten. Always False without a route tracker (nothing brakes)."""
        if self.route is None:
            return False
        pose_v = finite_vector(pose, 3, "pose")
        velocity_v = finite_vector(velocity, 3, "velocity")
        drive = self.route.update(self.follower.target(), pose_v[:2], velocity_v[:2],
                                  self.follower.route_id)
        if drive.braking:
            self.reset()
        return drive.braking

    def reset(self) -> None:
        """Forget the reference (a stale input): the next tick plans from the estimate."""
        if self.reference is not None:
            self.reference.reset()

    def at_rest(self, pose: ArrayLike) -> ReferenceSamples | None:
        """The reference standing at ``pose`` (3,) (braking, stopped, stale inputs); None
        without a reference."""
        if self.reference is None:
            return None
        return ReferenceSamples(self.sample_spacing_s, (ReferenceState.at_rest(pose),))

    def _standing(self, mode: DriveMode, pose: FloatArray, reached: Goal | None,
                  heading_taken: bool) -> GoalStep:
        """A tick without motion to track: the reference forgotten, standing at ``pose``."""
        self.reset()
        assert self.heading_rad is not None
        return GoalStep(mode, pose.copy(), None, None, self.at_rest(pose), reached,
                        self.heading_rad, heading_taken, converged=mode is DriveMode.STOP)

    def _check_reached(self, pose: FloatArray, t_s: float) -> Goal | None:
        """Pop the current goal if reached at ``pose`` (m, m, rad); with a reference only
        once it has arrived by ``t_s`` (s), a waypoint to pass once it has passed it, and
        a goal with a heading only within ``heading_tolerance_rad`` of it."""
        if self.reference is not None and not self.reference.arrived(t_s):
            return None
        goal = self.follower.queue.current
        if goal is not None and goal.yaw is not None and abs(
                wrap_angle(float(pose[2]) - goal.yaw)) > self.heading_tolerance_rad:
            return None
        return self.follower.check_reached(pose[:2], passed=self.reference is not None)

    def _passing_velocity(self, position_xy: FloatArray, heading: float) -> FloatArray | None:
        """The velocity (3,) to pass the current goal with, if it is a waypoint to pass
        (from the last goal, else ``position_xy``)."""
        goal, after = self.follower.queue.current, self.follower.next_goal
        if goal is None or not goal.passing or after is None:
            return None
        hold = self.follower.hold
        previous = position_xy if hold is None else (hold.x, hold.y)
        return waypoint_velocity(previous, (goal.x, goal.y), (after.x, after.y), heading,
                                 self.limits, self.waypoint_speed_fraction)
