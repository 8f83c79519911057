"""pid_baseline: a conventional PID position controller on the same topics and plant.

It replaces the three cascade loops: it holds the same goals (``core.goal_driver``,
without the cascade's station keeping and braking: without a goal it stops) on the same
topics (/goal_point, /goal_path, /goal_pose, /goal_reached), reads /observer/odom, and
publishes /wheel_cmd with the same per-axis limits and inverse kinematics. The math is
``pid.PidPositionController``. /cmd_vel and /cmd_vel_stamped take over as in the cascade
(``cmd_vel_interface.CmdVelOverride``): the ramped body twist, through the inverse
kinematics, is the wheel command itself.

With ``reference_trajectory`` (off by default, as for the cascade) it tracks the same
time-optimal reference (``core.reference``): the PID acts on the error to the reference's
pose, with its velocity fed forward, and the reference is published on /cascade/reference
so that a comparison sees what each controller tracked.
"""

from __future__ import annotations

import numpy as np

from omni_humanoid_control.cmd_vel_interface import CmdVelOverride
from omni_humanoid_control.config import PidBaselineConfig
from omni_humanoid_control.goal_interface import GoalInterface
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.goal_driver import DriveMode, GoalDriver
from omni_humanoid_core.goals import GoalFollower
from omni_humanoid_core.kinematics import rotate_world_to_body
from omni_humanoid_core.pid import PidPositionController
from omni_humanoid_core.reference import ReferenceGenerator, ReferenceSamples
from omni_humanoid_core.ticks import Tick
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import (
    decode_pose_velocity,
    joint_state_bytes,
)
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.reference_msg import reference_bytes


class PidBaselineNode(LoopNode[PidBaselineConfig]):
    """Thin wrapper of :class:`pid.PidPositionController` and :class:`goal_driver.GoalDriver`."""

    def __init__(self) -> None:
        super().__init__("pid_baseline", PidBaselineConfig, {"odom": "observer_rate_hz"},
                         check_cascade_rates=False)
        config = self.config
        self.pid = PidPositionController(config.gains, self.limits)
        # Without a route tracker: no goal stops the PID (no station, no braking).
        self.driver = GoalDriver(
            GoalFollower(config.goal_workspace, config.criterion), self.limits,
            heading_rad=None if config.hold_initial_heading else config.heading_ref_rad,
            reference=(ReferenceGenerator(config.reference_limits, config.jerk,
                                          config.replan_error_m)
                       if config.reference_trajectory else None),
            sample_spacing_s=1.0 / config.rate_hz, lead_s=config.reference_lead_s,
            waypoint_speed_fraction=config.waypoint_speed_fraction,
            pass_waypoints=config.pass_waypoints,
            heading_tolerance_rad=config.heading_tolerance_rad)
        self.cmd_vel = CmdVelOverride(self, self.driver, config, config, self.diagnostics,
                                      self.body_velocity)
        self.goals = GoalInterface(self, self.driver, diagnostics=self.diagnostics,
                                   busy=lambda: self.cmd_vel.busy)
        self.reference_pub = self.publisher(topics.REFERENCE)
        self.wheel_names = list(self.robot.base.wheel_names)
        self._started = False
        self.pub = self.publisher(topics.WHEEL_CMD)
        self.input("odom", topics.OBSERVER_ODOM, decode_pose_velocity)

    def ready(self) -> bool:
        # Lockstep: the run starts with the first goal (docs/lockstep.md).
        self._started = (self._started or self.driver.follower.target() is not None
                         or self.cmd_vel.busy)
        return self._started

    def step(self, tick: Tick) -> None:
        pose, velocity_hat = tick.value("odom")
        commanded = self.cmd_vel.step(tick, float(pose[2]))
        if commanded is not None:  # the ramped twist is the wheel command itself
            self.pid.reset()
            self.converged = False
            self._publish_reference(tick, self.driver.at_rest(pose))
            self._publish(tick, self.kinematics.inverse(commanded))
            return
        drive = self.driver.step(tick.t_s, pose, velocity_hat)
        self.goals.announce(drive, self.stamp(tick))
        self.converged = drive.converged
        if drive.mode is DriveMode.STOP:
            self._stop(tick, drive.samples)
            return
        self._publish_reference(tick, drive.samples)
        velocity = self.pid.update(drive.target, pose, tick.dt_s, drive.feed_forward)
        body = rotate_world_to_body(velocity, float(pose[2]))
        self._publish(tick, self.kinematics.inverse(body))

    def on_stale(self, tick: Tick) -> None:
        self.driver.reset()
        odom = tick.inputs["odom"]
        self.cmd_vel.release(None if odom is None else float(odom[1][0][2]))
        self._stop(tick, None if odom is None else self.driver.at_rest(odom[1][0]))

    def _stop(self, tick: Tick, samples: ReferenceSamples | None) -> None:
        """Zero command and the PID forgotten; ``samples``: the reference standing."""
        self.pid.reset()
        self._publish_reference(tick, samples)
        self._publish(tick, np.zeros(4))

    def _publish_reference(self, tick: Tick, samples: ReferenceSamples | None) -> None:
        if samples is not None:
            self.reference_pub.publish(reference_bytes(tick.t_ns, samples))

    def _publish(self, tick: Tick, wheel_cmd: FloatArray) -> None:
        self.pub.publish(joint_state_bytes(tick.t_ns, self.wheel_names, velocity=wheel_cmd))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``pid_baseline``."""
    return run_node(PidBaselineNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
