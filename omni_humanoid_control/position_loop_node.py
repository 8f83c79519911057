"""position_loop: Prop. 5, the slowest loop. Holds the goal queue (``core.goal_driver``).

With no goal (at start, or after an empty /goal_path cancels the queue) it keeps station
at the pose it had then; after the last goal it holds that goal. A route replaced while
the robot moves (pre-emption or cancel) first brakes it to rest: the wheel-rate
reference is zero, so the velocity loop decelerates at max_acceleration (``core.route``),
and the first zero goes out at once, stamped with the newest odometry.

With ``reference_trajectory`` (off by default) each segment gets a time-optimal, jerk-limited
reference (``core.reference``): the loop closes the error to the reference's pose now,
with its velocity fed forward, instead of the error to the goal.

Subscribes /observer/odom (fused pose); publishes /cascade/wheel_rate_ref (JointState:
position = the wheel-angle step Phi_{t+1} - Phi_hat_t of step 1, eq 33; velocity = the
wheel-rate reference dPhi_{t+1}/dt of feedback 1) and /cascade/reference (the reference
over the next period, on the velocity loop's grid) for the velocity loop,
/cascade/predicted_pose (step 6, eq 34: the pose one period ahead) and /goal_reached.
The math is ``position_loop.PositionLoop``.

/cmd_vel and /cmd_vel_stamped (``cmd_vel_interface.CmdVelOverride``) enter below the
goals: while they drive, the body twist, ramped under the limits, is the wheel-rate
reference itself (the reference published stands still: nothing is fed forward).
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseStamped

from omni_humanoid_control.cmd_vel_interface import CmdVelOverride
from omni_humanoid_control.config import PositionLoopConfig
from omni_humanoid_control.goal_interface import GoalInterface
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.goal_driver import DriveMode, GoalDriver
from omni_humanoid_core.goals import GoalFollower
from omni_humanoid_core.position_loop import PositionLoop
from omni_humanoid_core.reference import ReferenceGenerator, ReferenceSamples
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
    """Thin wrapper of :class:`position_loop.PositionLoop` and :class:`goal_driver.GoalDriver`."""

    def __init__(self) -> None:
        super().__init__("position_loop", PositionLoopConfig, {"odom": "observer_rate_hz"})
        config = self.config
        # With a reference, it is on the segment: no separate cross-track term.
        horizon_s, cross_track_s = (
            (config.reference_horizon_s, None) if config.reference_trajectory
            else (config.horizon_s, config.cross_track_horizon_s or None))
        self.loop = PositionLoop(self.kinematics, self.limits, horizon_s,
                                 config.decel_fraction, cross_track_s, config.form)
        # The reference is published on the velocity loop's grid over one period; the
        # velocity loop reads it reference_lead_s ahead, so the samples cover that too.
        count = (round(config.velocity_rate_hz / config.position_rate_hz) + 1
                 + math.ceil(config.reference_lead_s * config.velocity_rate_hz))
        self.driver = GoalDriver(
            GoalFollower(config.goal_workspace, config.criterion), self.limits,
            heading_rad=None if config.hold_initial_heading else config.heading_ref_rad,
            route=RouteTracker(),
            reference=(ReferenceGenerator(config.reference_limits, config.jerk,
                                          config.replan_error_m)
                       if config.reference_trajectory else None),
            sample_spacing_s=1.0 / config.velocity_rate_hz, sample_count=count,
            lead_s=config.reference_lead_s,
            waypoint_speed_fraction=config.waypoint_speed_fraction,
            pass_waypoints=config.pass_waypoints,
            heading_tolerance_rad=config.heading_tolerance_rad)
        self.cmd_vel = CmdVelOverride(self, self.driver, config, config, self.diagnostics,
                                      self.body_velocity)
        self.goals = GoalInterface(self, self.driver, on_route_change=self._brake_now,
                                   diagnostics=self.diagnostics,
                                   busy=lambda: self.cmd_vel.busy)
        self.wheel_names = list(self.robot.base.wheel_names)
        self._started = False
        self._last_published_ns = -1
        self.pub = self.publisher(topics.WHEEL_RATE_REF)
        self.prediction_pub = self.publisher(topics.PREDICTED_POSE)
        self.reference_pub = self.publisher(topics.REFERENCE)
        self.input("odom", topics.OBSERVER_ODOM, decode_pose_velocity)

    def ready(self) -> bool:
        # Lockstep: the run starts with the first goal (docs/lockstep.md).
        self._started = (self._started or self.driver.follower.target() is not None
                         or self.cmd_vel.busy)
        return self._started

    def step(self, tick: Tick) -> None:
        pose, velocity = tick.value("odom")
        commanded = self.cmd_vel.step(tick, float(pose[2]))
        if commanded is not None:
            rate_ref = self.kinematics.inverse(commanded)
            self.converged = False
            self._publish(tick, rate_ref * tick.dt_s, rate_ref, self.driver.at_rest(pose))
            self._publish_prediction(tick, pose)
            return
        drive = self.driver.step(tick.t_s, pose, velocity)
        self.goals.announce(drive, self.stamp(tick))
        self.converged = drive.converged
        if drive.mode is DriveMode.BRAKE:
            self._publish(tick, np.zeros(4), np.zeros(4), drive.samples)
            self._publish_prediction(tick, pose)
            return
        # Phi_hat = 0: step 1 is published as the increment Phi_{t+1} - Phi_hat_t (eq 33),
        # so the loop needs no raw sensor data (only the observer reads the encoders).
        out = self.loop.update(drive.target, pose, np.zeros(4), tick.dt_s, drive.segment_start,
                               drive.feed_forward)
        warning = heading_warning(float(out.error_world[2]))
        if warning is not None:
            self.get_logger().warning(warning, throttle_duration_sec=1.0)
        self._publish(tick, out.wheel_angle_goal, out.wheel_rate_ref, drive.samples)
        self._publish_prediction(tick, out.predicted_pose)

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
        if self.driver.replaced(pose, velocity):
            self.pub.publish(joint_state_bytes(stamp, self.wheel_names,
                                               position=np.zeros(4), velocity=np.zeros(4)))
            samples = self.driver.at_rest(pose)
            if samples is not None:  # the velocity loop takes both of one stamp
                self.reference_pub.publish(reference_bytes(stamp, samples))
            self._last_published_ns = stamp
            self.get_logger().info(
                f"route replaced at {float(np.hypot(*velocity[:2])):.3f} m/s: braking from "
                f"{stamp / 1e9:.3f} s")

    def on_stale(self, tick: Tick) -> None:
        self.driver.reset()
        odom = tick.inputs["odom"] or self.scheduler.inputs["odom"].newest
        pose = np.zeros(3) if odom is None else odom[1][0]
        self.cmd_vel.release(None if odom is None else float(pose[2]))
        self._publish(tick, np.zeros(4), np.zeros(4), self.driver.at_rest(pose))

    def _publish(self, tick: Tick, angle_step: FloatArray, rate_ref: FloatArray,
                 samples: ReferenceSamples | None) -> None:
        if tick.t_ns <= self._last_published_ns:
            return  # an immediate brake went out with a newer stamp
        self.pub.publish(joint_state_bytes(tick.t_ns, self.wheel_names, position=angle_step,
                                           velocity=rate_ref))
        if samples is not None:
            self.reference_pub.publish(reference_bytes(tick.t_ns, samples))
        self._last_published_ns = tick.t_ns


def main(args: list[str] | None = None) -> int:
    """Entry point of ``position_loop``."""
    return run_node(PositionLoopNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
