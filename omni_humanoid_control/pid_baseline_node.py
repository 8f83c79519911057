"""pid_baseline: a conventional PID position controller on the same topics and plant.

It replaces the three cascade loops: it holds the same goal interface (/goal_point,
/goal_path, /goal_reached), reads /observer/odom, and publishes /wheel_cmd with the same
per-axis limits and inverse kinematics. The math is ``pid.PidPositionController``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from omni_humanoid_control.core.checks import FloatArray
from omni_humanoid_control.core.kinematics import rotate_world_to_body
from omni_humanoid_control.core.pid import PidGains, PidPositionController
from omni_humanoid_control.core.ticks import Tick
from omni_humanoid_control.goal_interface import GoalConfig, GoalInterface
from omni_humanoid_control.loop_config import LoopConfig
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import decode_pose, joint_state_bytes
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import param


@dataclass(frozen=True, kw_only=True)
class PidBaselineConfig(GoalConfig, LoopConfig):
    """pid_baseline's parameters (its own, the goal ones and the shared loop ones)."""

    rate_hz: float = param(50.0, "PID tick rate in sim time (Hz).", 5.0, 1000.0)
    kp: float = param(1.2, "Proportional gain (1/s).", 0.01, 50.0)
    ki: float = param(0.1, "Integral gain (1/s^2).", 0.0, 50.0)
    kd: float = param(0.05, "Derivative gain on the measurement (dimensionless).", 0.0, 10.0)
    integral_limit: float = param(
        0.05, "Clamp of each axis' error integral (m s).", 0.0, 10.0)

    def __post_init__(self) -> None:
        LoopConfig.__post_init__(self)
        GoalConfig.__post_init__(self)
        _ = self.gains  # validates the gains at start-up

    @property
    def loop_rate_hz(self) -> float:
        """The PID's own rate."""
        return self.rate_hz

    @property
    def gains(self) -> PidGains:
        """The PID gains."""
        return PidGains(self.kp, self.ki, self.kd, self.integral_limit)


class PidBaselineNode(LoopNode[PidBaselineConfig]):
    """Thin wrapper of :class:`pid.PidPositionController`."""

    def __init__(self) -> None:
        super().__init__("pid_baseline", PidBaselineConfig, {"odom": "observer_rate_hz"},
                         check_cascade_rates=False)
        self.pid = PidPositionController(self.config.gains, self.limits)
        self.goals = GoalInterface(self, self.config)  # holds the first observed heading
        self.wheel_names = list(self.robot.base.wheel_names)
        self._started = False
        self.pub = self.publisher(topics.WHEEL_CMD)
        self.input("odom", topics.OBSERVER_ODOM, decode_pose)

    def ready(self) -> bool:
        # Lockstep: the run starts with the first goal (docs/lockstep.md).
        self._started = self._started or self.goals.target() is not None
        return self._started

    def step(self, tick: Tick) -> None:
        pose: FloatArray = self.value(tick, "odom")
        heading_ref = self.goals.heading(pose)
        self.goals.check_reached(pose[:2], self.stamp(tick))
        target = self.goals.target()
        if target is None:
            self.converged = True
            self.pid.reset()
            self._publish(tick, np.zeros(4))
            return
        self.converged = not self.goals.active
        velocity = self.pid.update((target.x, target.y, heading_ref), pose, tick.dt_s)
        body = rotate_world_to_body(velocity, float(pose[2]))
        self._publish(tick, self.kinematics.inverse(body))

    def on_stale(self, tick: Tick) -> None:
        self.pid.reset()
        self._publish(tick, np.zeros(4))

    def _publish(self, tick: Tick, wheel_cmd: FloatArray) -> None:
        self.pub.publish(joint_state_bytes(tick.t_ns, self.wheel_names, velocity=wheel_cmd))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``pid_baseline``."""
    return run_node(PidBaselineNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
