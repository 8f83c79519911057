"""Time-optimal, jerk-limited references along the route's straight segments (Ruckig).

The paper's cascade (Table 1) is second order: the velocity and acceleration loops exist
to follow a velocity and an acceleration. Driven by the pose error alone, the position
loop reconstructs them from an exponential approach, which wastes time near every goal.
Here each segment gets a reference: the time-optimal trajectory under per-axis velocity,
acceleration and jerk limits (Ruckig, Berscheid and Kroger 2021), from the state the
robot is in to rest at the goal. The position loop tracks its pose, and the velocity and
acceleration loops take its velocity and acceleration as feed-forward.

Frames: the per-axis limits are the base's (``base_link``), and the loops hold the
heading, so the x and y axes are planned in the frame of the held heading, where the
body-frame limits apply as they are; yaw is the third axis. Phase synchronisation makes
the three axes share one profile shape, so a trajectory whose start velocity lies along
the displacement is a straight segment in the plane. From a moving state whose velocity
is not along the segment (a re-plan to a new goal while moving) Ruckig falls back to
time synchronisation: the axes end together, and the path bends as little as the limits
allow. A plan from the *estimate* (the first one, after a reset, after a large tracking
error) keeps only the part of the estimated velocity along the displacement: a first
version kept all of it, and the estimate's noise-level velocity at rest (about 1 mm/s,
in no particular direction) made every segment start curved, 19 mm off the segment in
its first 0.1 m. It also starts at the held heading rather than the estimated yaw, whose
error is the feedback's to correct. A goal is reached only once the reference has
arrived there (:meth:`ReferenceGenerator.arrived`), so the next segment starts from rest
at the goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruckig
from numpy.typing import ArrayLike

from omni_humanoid_core.checks import FloatArray, check_positive, finite_vector
from omni_humanoid_core.kinematics import (
    rotate_body_to_world,
    rotate_world_to_body,
    wrap_angle,
)
from omni_humanoid_core.limits import AxisLimits


@dataclass(frozen=True)
class ReferenceState:
    """A point of the reference in ``odom``: (x, y, yaw) pose, velocity and acceleration."""

    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    @classmethod
    def at_rest(cls, pose: ArrayLike) -> ReferenceState:
        """Standing at ``pose`` (3,)."""
        return cls(finite_vector(pose, 3, "pose").copy(), np.zeros(3), np.zeros(3))


@dataclass(frozen=True)
class ReferenceSamples:
    """The reference over one position-loop period, as published: ``states[k]`` is the
    reference ``k * spacing_s`` after the position loop's tick (the velocity loop's grid).

    Example:
        >>> rest = ReferenceState.at_rest([0, 0, 0])
        >>> moving = ReferenceState(np.zeros(3), np.array([0.1, 0, 0]), np.array([0.5, 0, 0]))
        >>> samples = ReferenceSamples(0.02, (rest, moving))
        >>> [v.tolist() for v in samples.feed_forward(0.02)]
        [[0.1, 0.0, 0.0], [0.5, 0.0, 0.0]]
    """

    spacing_s: float
    states: tuple[ReferenceState, ...]

    def __post_init__(self) -> None:
        check_positive(self.spacing_s, "spacing_s")
        if not self.states:
            raise ValueError("a reference needs at least one state")

    def feed_forward(self, since_s: float, lead_s: float = 0.0
                     ) -> tuple[FloatArray, FloatArray]:
        """(velocity change, acceleration) ``since_s + lead_s`` after the first state: the
        change is against the state at ``lead_s`` (the velocity the position loop fed
        forward). Each is the sample nearest its time, the last one beyond the period."""
        state, base = self._nearest(since_s + lead_s), self._nearest(lead_s)
        return state.velocity - base.velocity, state.acceleration

    def _nearest(self, t_s: float) -> ReferenceState:
        return self.states[min(max(round(t_s / self.spacing_s), 0), len(self.states) - 1)]


class SegmentPlan:
    """One time-optimal trajectory from ``start`` to rest at ``goal`` (3,), in ``odom``.

    Args:
        start: the state it starts from (its velocity and acceleration are kept: a
            re-plan is continuous in both).
        goal: (x, y, yaw) to stop at; the yaw is reached the short way round.
        heading: the held heading (rad) whose frame the per-axis limits apply in.
        limits: per-axis velocity and acceleration limits.
        max_jerk: per-axis jerk limits (m/s^3, m/s^3, rad/s^3).
        target_velocity: (3,) in ``odom``, the velocity to pass the goal with (a waypoint
            passed without stopping, :func:`waypoint_velocity`); None: rest there.

    Example:
        >>> limits = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
        >>> plan = SegmentPlan(ReferenceState.at_rest([0, 0, 0]), [1.0, 0.0, 0.0], 0.0,
        ...                    limits, (8.0, 8.0, 20.0))
        >>> round(plan.duration_s, 3)  # 1/0.4 + 0.4/0.8 + 0.8/8: trapezoid plus jerk
        3.1
        >>> plan.sample(1.55).velocity.round(3).tolist()  # cruising, half way
        [0.4, 0.0, 0.0]
    """

    def __init__(self, start: ReferenceState, goal: ArrayLike, heading: float,
                 limits: AxisLimits, max_jerk: tuple[float, float, float],
                 target_velocity: ArrayLike | None = None) -> None:
        goal_v = finite_vector(goal, 3, "goal")
        self.target_velocity = (np.zeros(3) if target_velocity is None
                                else finite_vector(target_velocity, 3, "target_velocity"))
        if not math.isfinite(heading):
            raise ValueError(f"heading must be finite, got {heading}")
        for j in max_jerk:
            check_positive(j, "max_jerk")
        self.heading = heading
        self.goal = goal_v.copy()
        self.goal[2] = float(start.pose[2]) + wrap_angle(float(goal_v[2] - start.pose[2]))
        self.start = start
        planner_input = ruckig.InputParameter(3)
        planner_input.current_position = self._to_plan(start.pose).tolist()
        planner_input.current_velocity = self._to_plan(start.velocity).tolist()
        planner_input.current_acceleration = self._to_plan(start.acceleration).tolist()
        planner_input.target_position = self._to_plan(self.goal).tolist()
        planner_input.target_velocity = self._to_plan(self.target_velocity).tolist()
        planner_input.max_velocity = list(limits.max_velocity)
        planner_input.max_acceleration = list(limits.max_acceleration)
        planner_input.max_jerk = list(max_jerk)
        planner_input.synchronization = ruckig.Synchronization.Phase
        self._trajectory = ruckig.Trajectory(3)
        result = ruckig.Ruckig(3).calculate(planner_input, self._trajectory)
        if result != ruckig.Result.Working:
            raise ValueError(f"no trajectory from {start} to {goal_v}: Ruckig says {result}")
        self.duration_s = float(self._trajectory.duration)

    def _to_plan(self, world: FloatArray) -> FloatArray:
        """(x, y, yaw) of ``odom`` in the frame of the held heading (yaw unchanged)."""
        return rotate_world_to_body(world, self.heading)

    def sample(self, t_s: float) -> ReferenceState:
        """The reference ``t_s`` seconds after the plan's start (at the goal with the
        target velocity after its end, the start before it)."""
        t = min(max(t_s, 0.0), self.duration_s)
        position, velocity, acceleration = self._trajectory.at_time(t)
        if t >= self.duration_s:  # exactly at the goal, not Ruckig's last digits
            return ReferenceState(self.goal.copy(), self.target_velocity.copy(), np.zeros(3))
        return ReferenceState(
            rotate_body_to_world(np.asarray(position, dtype=np.float64), self.heading),
            rotate_body_to_world(np.asarray(velocity, dtype=np.float64), self.heading),
            rotate_body_to_world(np.asarray(acceleration, dtype=np.float64), self.heading))


class ReferenceGenerator:
    """The reference for the goal the route tracker gives, re-planned when needed.

    A plan is made when the goal changes (the next goal, a pre-empting route, or a
    station to keep). It starts from the current reference state, so velocity and
    acceleration stay continuous, unless there is no plan yet or the robot is more than
    ``replan_error_m`` off the reference: then it starts from the estimated position at
    the goal's yaw (the held heading), with the part of the estimated velocity along the
    way to the goal (zero acceleration; module docstring), and a tracking re-plan is
    counted in :attr:`replans`.

    Args:
        limits: per-axis velocity and acceleration limits.
        max_jerk: per-axis jerk limits.
        replan_error_m: a tracking error beyond this re-plans from the estimate.

    Example:
        >>> limits = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
        >>> generator = ReferenceGenerator(limits, (8.0, 8.0, 20.0))
        >>> ref = generator.update(0.0, [1.0, 0.0, 0.0], [0, 0, 0], [0, 0, 0], heading=0.0)
        >>> ref.velocity.tolist()  # at the start, at rest
        [0.0, 0.0, 0.0]
        >>> ref = generator.update(10.0, [1.0, 0.0, 0.0], [1, 0, 0], [0, 0, 0], heading=0.0)
        >>> ref.pose.tolist(), generator.replans
        ([1.0, 0.0, 0.0], 0)
    """

    def __init__(self, limits: AxisLimits, max_jerk: tuple[float, float, float],
                 replan_error_m: float = 0.05) -> None:
        self.limits = limits
        self.max_jerk = max_jerk
        self.replan_error_m = check_positive(replan_error_m, "replan_error_m")
        self.replans = 0
        self._plan: SegmentPlan | None = None
        self._plan_start_s = 0.0
        self._target_velocity: ArrayLike | None = None
        self._plan_yaw = False

    def reset(self) -> None:
        """Forget the plan (braking, a fault): the next update plans from the estimate."""
        self._plan = None

    def update(self, t_s: float, goal: ArrayLike, pose_hat: ArrayLike,
               velocity_hat: ArrayLike, *, heading: float,
               target_velocity: ArrayLike | None = None,
               plan_yaw: bool = False) -> ReferenceState:
        """The reference at time ``t_s`` (s) for ``goal`` (3,), given the estimated pose
        and velocity (3,) in ``odom`` and the held ``heading`` (rad); ``target_velocity``
        (3,): pass the goal with it (a waypoint) instead of stopping. ``plan_yaw``: a goal
        with a heading of its own (/goal_pose): a plan from the estimate starts at the
        estimated yaw, so the turn to the goal's yaw is planned with x and y (else it
        starts at the goal's yaw: the held heading's error is the feedback's)."""
        self._plan_yaw = plan_yaw
        self._target_velocity = target_velocity
        goal_v = finite_vector(goal, 3, "goal")
        pose = finite_vector(pose_hat, 3, "pose_hat")
        velocity = finite_vector(velocity_hat, 3, "velocity_hat")
        plan = self._plan
        if plan is None:
            start = _from_estimate(pose, velocity, goal_v, self._plan_yaw)
            self._start(t_s, start, goal_v, heading)
        elif not np.array_equal(plan.goal[:2], goal_v[:2]) or plan.heading != heading:
            self._start(t_s, self.sample(t_s), goal_v, heading)
        reference = self.sample(t_s)
        if float(np.hypot(*(reference.pose[:2] - pose[:2]))) > self.replan_error_m:
            self.replans += 1
            start = _from_estimate(pose, velocity, goal_v, self._plan_yaw)
            self._start(t_s, start, goal_v, heading)
            reference = self.sample(t_s)
        return reference

    def arrived(self, t_s: float) -> bool:
        """True when the current plan has come to rest at its goal by ``t_s`` (s)."""
        plan = self._plan
        return plan is not None and t_s - self._plan_start_s >= plan.duration_s

    def sample(self, t_s: float) -> ReferenceState:
        """The current plan's reference at ``t_s``; ValueError before the first plan."""
        if self._plan is None:
            raise ValueError("no reference planned yet")
        return self._plan.sample(t_s - self._plan_start_s)

    def _start(self, t_s: float, state: ReferenceState, goal: FloatArray, heading: float
               ) -> None:
        self._plan = SegmentPlan(state, goal, heading, self.limits, self.max_jerk,
                                 self._target_velocity)
        self._plan_start_s = t_s


def waypoint_velocity(previous_xy: ArrayLike, waypoint_xy: ArrayLike, next_xy: ArrayLike,
                      heading: float, limits: AxisLimits, fraction: float) -> FloatArray:
    """The velocity (3,) in ``odom`` to pass ``waypoint_xy`` with, between the segments
    from ``previous_xy`` and to ``next_xy``: along the bisector of their directions, at
    ``fraction`` of the largest speed the per-axis limits allow in that direction (in the
    frame of the held ``heading``), times ``cos(turn / 2)``, so a straight continuation
    keeps the speed and a reversal stops. Zero yaw rate.

    Example:
        >>> limits = AxisLimits((0.4, 0.4, 1.0), (0.8, 0.8, 2.0))
        >>> waypoint_velocity([0, 0], [1, 0], [2, 0], 0.0, limits, 0.5).round(3).tolist()
        [0.2, 0.0, 0.0]
        >>> waypoint_velocity([0, 0], [1, 0], [1, 1], 0.0, limits, 0.5).round(3).tolist()
        [0.141, 0.141, 0.0]
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction}")
    here = finite_vector(waypoint_xy, 2, "waypoint_xy")
    incoming = here - finite_vector(previous_xy, 2, "previous_xy")
    outgoing = finite_vector(next_xy, 2, "next_xy") - here
    lengths = float(np.linalg.norm(incoming)), float(np.linalg.norm(outgoing))
    if min(lengths) < 1e-9:
        return np.zeros(3)
    bisector = incoming / lengths[0] + outgoing / lengths[1]
    norm = float(np.linalg.norm(bisector))
    if norm < 1e-9:  # a reversal: stop there
        return np.zeros(3)
    direction = bisector / norm
    cos_half_turn = norm / 2.0
    body = rotate_world_to_body(np.array([direction[0], direction[1], 0.0]), heading)
    ratios = [v / abs(float(d)) for v, d in zip(limits.max_velocity[:2], body[:2], strict=True)
              if abs(float(d)) > 1e-12]
    speed = fraction * cos_half_turn * min(ratios)
    return np.array([direction[0] * speed, direction[1] * speed, 0.0])


def _from_estimate(pose: FloatArray, velocity: FloatArray, goal: FloatArray,
                   keep_yaw: bool = False) -> ReferenceState:
    """A plan's start at the estimated position and the goal's yaw (the estimated yaw
    with ``keep_yaw``: a goal with a heading, whose turn is planned), with the part of
    ``velocity`` along the displacement to ``goal``, at zero acceleration.

    The yaw starts at the goal's (the held heading): the estimate's yaw off it is an
    error for the yaw feedback, not a motion to plan. Planned from the estimate, a first
    plan started at one early compass sample's noise (0.37 deg on sweep seed 2), and the
    robot swung 0.69 deg while the filter settled."""
    start = pose.copy()
    if keep_yaw:
        start[2] = goal[2] - wrap_angle(float(goal[2] - pose[2]))  # the short way round
    else:
        start[2] = goal[2]
    displacement = goal - start
    length = float(np.linalg.norm(displacement))
    along = velocity if length < 1e-9 else (
        displacement * float(displacement @ velocity) / length**2)
    return ReferenceState(start, np.asarray(along, dtype=np.float64), np.zeros(3))
