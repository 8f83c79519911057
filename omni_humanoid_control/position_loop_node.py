"""position_loop: Prop. 5, the slowest loop. Holds the goal queue (goal_interface.py).

With no goal (at start, or after an empty /goal_path cancels the queue) it keeps station
at the pose it had then; after the last goal it holds that goal. A route replaced while
the robot moves (pre-emption or cancel) first brakes it to rest: the wheel-rate
reference is zero, so the velocity loop decelerates at max_acceleration (``core.route``).

With ``reference_trajectory`` (off by default) each segment gets a time-optimal, jerk-limited
reference (``core.reference``): the loop closes the error to the reference's pose now,
with its velocity fed forward, instead of the error to the goal.

Subscribes /observer/odom (fused pose); publishes /cascade/wheel_rate_ref (JointState:
position = the wheel-angle step Phi_{t+1} - Phi_hat_t of step 1, eq 33; velocity = the
wheel-rate reference dPhi_{t+1}/dt of feedback 1) and /cascade/reference (the reference
over the next period, on the velocity loop's grid) for the velocity loop,
/cascade/predicted_pose (step 6, eq 34: the pose one period ahead) and /goal_reached.
The math is ``position_loop.PositionLoop``.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseStamped

from omni_humanoid_control.config import PositionLoopConfig
from omni_humanoid_control.goal_interface import GoalInterface
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.position_loop import PositionLoop
from omni_humanoid_core.reference import (
    ReferenceGenerator,
    ReferenceSamples,
    ReferenceState,
)
from omni_humanoid_core.route import RouteTracker, heading_warning
from omni_humanoid_core.ticks import Tick
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import (
    decode_pose_velocity,
    joint_state_bytes,
    quaternion_from_yaw,
)
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.reference_msg import reference_bytes


class PositionLoopNode(LoopNode[PositionLoopConfig]):
    """Thin wrapper of :class:`position_loop.PositionLoop` and :class:`route.RouteTracker`."""

    def __init__(self) -> None:
        super().__init__("position_loop", PositionLoopConfig, {"odom": "observer_rate_hz"})
        config = self.config
        # With a reference, it is on the segment: no separate cross-track term.
        horizon_s, cross_track_s = (
            (config.reference_horizon_s, None) if config.reference_trajectory
            else (config.horizon_s, config.cross_track_horizon_s or None))
        self.loop = PositionLoop(self.kinematics, self.limits, horizon_s,
                                 config.decel_fraction, cross_track_s, config.form)
        self.goals = GoalInterface(self, config, on_route_change=self._brake_now,
                                   pass_waypoints=config.pass_waypoints)
        self.route = RouteTracker()
        self.reference = (ReferenceGenerator(config.reference_limits, config.jerk,
                                             config.replan_error_m)
                          if config.reference_trajectory else None)
        # The reference is published on the velocity loop's grid over one period.
        self._reference_spacing_s = 1.0 / config.velocity_rate_hz
        # The velocity loop reads it reference_lead_s ahead: the samples cover that too.
        self._reference_count = (round(config.velocity_rate_hz / config.position_rate_hz) + 1
                                 + math.ceil(config.reference_lead_s * config.velocity_rate_hz))
        self._lead_s = config.reference_lead_s
        self.wheel_names = list(self.robot.base.wheel_names)
        self._started = False
        self._last_published_ns = -1
        self.pub = self.publisher(topics.WHEEL_RATE_REF)
        self.prediction_pub = self.publisher(topics.PREDICTED_POSE)
        self.reference_pub = self.publisher(topics.REFERENCE)
        self.input("odom", topics.OBSERVER_ODOM, decode_pose_velocity)

    def ready(self) -> bool:
        # Lockstep: the run starts with the first goal (docs/lockstep.md).
        self._started = self._started or self.goals.target() is not None
        return self._started

    def step(self, tick: Tick) -> None:
        pose, velocity = self.value(tick, "odom")
        heading_ref = self.goals.heading(pose)
        self.goals.check_reached(pose[:2], self.stamp(tick), reference=self.reference,
                                 t_s=tick.t_s)
        drive = self.route.update(self.goals.target(), pose[:2], velocity[:2],
                                  self.goals.follower.route_id)
        if drive.braking:
            self.converged = False
            if self.reference is not None:
                self.reference.reset()
            self._publish(tick, np.zeros(4), np.zeros(4), self._at_rest(pose))
            self._publish_prediction(tick, pose)
            return
        goal = np.array([drive.goal_xy[0], drive.goal_xy[1], heading_ref])
        target, feed_forward, samples = goal, None, None
        if self.reference is not None:
            # The pose now, its velocity reference_lead_s ahead.
            now, feed_forward = self.goals.follow_reference(
                self.reference, tick.t_s, goal, pose, velocity, heading_ref, self.limits,
                self.config.waypoint_speed_fraction, self._lead_s)
            target = now.pose
            samples = ReferenceSamples(self._reference_spacing_s, tuple(
                self.reference.sample(tick.t_s + k * self._reference_spacing_s)
                for k in range(self._reference_count)))
        # Phi_hat = 0: step 1 is published as the increment Phi_{t+1} - Phi_hat_t (eq 33),
        # so the loop needs no raw sensor data (only the observer reads the encoders).
        out = self.loop.update(target, pose, np.zeros(4), tick.dt_s, drive.segment_start,
                               feed_forward)
        self.converged = not self.goals.active
        warning = heading_warning(float(out.error_world[2]))
        if warning is not None:
            self.get_logger().warning(warning, throttle_duration_sec=1.0)
        self._publish(tick, out.wheel_angle_goal, out.wheel_rate_ref, samples)
        self._publish_prediction(tick, out.predicted_pose)

    def _at_rest(self, pose: FloatArray) -> ReferenceSamples:
        """A reference standing at ``pose`` (braking, stale inputs)."""
        return ReferenceSamples(self._reference_spacing_s, (ReferenceState.at_rest(pose),))

    def _publish_prediction(self, tick: Tick, pose: FloatArray) -> None:
        prediction = PoseStamped()
        prediction.header.stamp = self.stamp(tick)
        prediction.header.frame_id = "odom"
        prediction.pose.position.x, prediction.pose.position.y = pose[:2]
        prediction.pose.orientation = quaternion_from_yaw(float(pose[2]))
        self.prediction_pub.publish(prediction)

    def _brake_now(self) -> None:
        """A route replaced while moving brakes at once, not at the next 10 Hz tick (up to
        40 mm later at 0.4 m/s): zero reference stamped with the newest odometry."""
        newest = self.scheduler.inputs["odom"].newest
        if newest is None or self.fault:
            return
        # After the newest odometry, or just after a tick that used it (stamps increase).
        stamp, (pose, velocity) = max(newest[0], self._last_published_ns + 1), newest[1]
        drive = self.route.update(self.goals.target(), pose[:2], velocity[:2],
                                  self.goals.follower.route_id)
        if drive.braking:
            self.pub.publish(joint_state_bytes(stamp, self.wheel_names,
                                               position=np.zeros(4), velocity=np.zeros(4)))
            if self.reference is not None:  # the velocity loop takes both of one stamp
                self.reference.reset()
                self.reference_pub.publish(reference_bytes(stamp, self._at_rest(pose)))
            self._last_published_ns = stamp
            self.get_logger().info(
                f"route replaced at {float(np.hypot(*velocity[:2])):.3f} m/s: braking from "
                f"{stamp / 1e9:.3f} s")

    def on_stale(self, tick: Tick) -> None:
        if self.reference is not None:
            self.reference.reset()
        odom = tick.inputs["odom"] or self.scheduler.inputs["odom"].newest
        pose = np.zeros(3) if odom is None else odom[1][0]
        self._publish(tick, np.zeros(4), np.zeros(4), self._at_rest(pose))

    def _publish(self, tick: Tick, angle_step: FloatArray, rate_ref: FloatArray,
                 samples: ReferenceSamples | None = None) -> None:
        if tick.t_ns <= self._last_published_ns:
            return  # an immediate brake went out with a newer stamp
        self.pub.publish(joint_state_bytes(tick.t_ns, self.wheel_names, position=angle_step,
                                           velocity=rate_ref))
        if self.reference is not None and samples is not None:
            self.reference_pub.publish(reference_bytes(tick.t_ns, samples))
        self._last_published_ns = tick.t_ns


def main(args: list[str] | None = None) -> int:
    """Entry point of ``position_loop``."""
    return run_node(PositionLoopNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
