"""pid_baseline: a conventional PID position controller on the same topics and plant.

It replaces the three cascade loops: it holds the same goal interface (/goal_point,
/goal_path, /goal_reached), reads /observer/odom, and publishes /wheel_cmd with the same
per-axis limits and inverse kinematics. The math is ``pid.PidPositionController``.

With ``reference_trajectory`` (off by default, as for the cascade) it tracks the same
time-optimal reference (``core.reference``): the PID acts on the error to the reference's
pose, with its velocity fed forward, and the reference is published on /cascade/reference
so that a comparison sees what each controller tracked.
"""

from __future__ import annotations

import numpy as np

from omni_humanoid_control.config import PidBaselineConfig
from omni_humanoid_control.goal_interface import GoalInterface
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.kinematics import rotate_world_to_body
from omni_humanoid_core.pid import PidPositionController
from omni_humanoid_core.reference import (
    ReferenceGenerator,
    ReferenceSamples,
    ReferenceState,
)
from omni_humanoid_core.ticks import Tick
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import (
    decode_pose_velocity,
    joint_state_bytes,
)
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.reference_msg import reference_bytes


class PidBaselineNode(LoopNode[PidBaselineConfig]):
    """Thin wrapper of :class:`pid.PidPositionController`."""

    def __init__(self) -> None:
        super().__init__("pid_baseline", PidBaselineConfig, {"odom": "observer_rate_hz"},
                         check_cascade_rates=False)
        self.pid = PidPositionController(self.config.gains, self.limits)
        self.goals = GoalInterface(self, self.config,
                                   pass_waypoints=self.config.pass_waypoints)
        self.reference = (ReferenceGenerator(self.config.reference_limits, self.config.jerk,
                                             self.config.replan_error_m)
                          if self.config.reference_trajectory else None)
        self.reference_pub = self.publisher(topics.REFERENCE)
        self.wheel_names = list(self.robot.base.wheel_names)
        self._started = False
        self.pub = self.publisher(topics.WHEEL_CMD)
        self.input("odom", topics.OBSERVER_ODOM, decode_pose_velocity)

    def ready(self) -> bool:
        # Lockstep: the run starts with the first goal (docs/lockstep.md).
        self._started = self._started or self.goals.target() is not None
        return self._started

    def step(self, tick: Tick) -> None:
        pose, velocity_hat = self.value(tick, "odom")
        heading_ref = self.goals.heading(pose)
        self.goals.check_reached(pose[:2], self.stamp(tick), reference=self.reference,
                                 t_s=tick.t_s)
        target = self.goals.target()
        if target is None:
            self.converged = True
            self._stop(tick, pose)
            return
        self.converged = not self.goals.active
        goal, feed_forward = np.array([target.x, target.y, heading_ref]), None
        if self.reference is not None:
            # The pose now, its velocity reference_lead_s ahead (as the cascade).
            now, feed_forward = self.goals.follow_reference(
                self.reference, tick.t_s, goal, pose, velocity_hat, heading_ref, self.limits,
                self.config.waypoint_speed_fraction, self.config.reference_lead_s)
            goal = now.pose
            self._publish_reference(tick, now)
        velocity = self.pid.update(goal, pose, tick.dt_s, feed_forward)
        body = rotate_world_to_body(velocity, float(pose[2]))
        self._publish(tick, self.kinematics.inverse(body))

    def on_stale(self, tick: Tick) -> None:
        odom = tick.inputs["odom"]
        self._stop(tick, None if odom is None else odom[1][0])

    def _stop(self, tick: Tick, pose: FloatArray | None) -> None:
        """Zero command, the PID and the reference forgotten (standing at ``pose``)."""
        self.pid.reset()
        if self.reference is not None:
            self.reference.reset()
            if pose is not None:
                self._publish_reference(tick, ReferenceState.at_rest(pose))
        self._publish(tick, np.zeros(4))

    def _publish_reference(self, tick: Tick, state: ReferenceState) -> None:
        samples = ReferenceSamples(1.0 / self.rate_hz, (state,))
        self.reference_pub.publish(reference_bytes(tick.t_ns, samples))

    def _publish(self, tick: Tick, wheel_cmd: FloatArray) -> None:
        self.pub.publish(joint_state_bytes(tick.t_ns, self.wheel_names, velocity=wheel_cmd))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``pid_baseline``."""
    return run_node(PidBaselineNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
