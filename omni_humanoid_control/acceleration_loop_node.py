"""acceleration_loop: Prop. 7 (eqs 44-45), feedback 3 and step 5: the fastest loop.

Subscribes /cascade/accel_ref (from velocity_loop), /observer/accel and /observer/odom;
publishes /cascade/accel_cmd (AccelStamped in odom: u''_{t+1} of step 4) and /wheel_cmd
(JointState velocity: Phi'_{t+1} of step 5, rad/s). When an input is stale the wheels
are commanded to zero and the loop state is reset. The math is
``acceleration_loop.AccelerationLoop``.
"""

from __future__ import annotations

import numpy as np

from omni_humanoid_control.config import AccelerationLoopConfig
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_core.acceleration_loop import ACCELERATION_CONVERGED, AccelerationLoop
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.ticks import Tick
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import (
    decode_planar,
    decode_pose_velocity,
    joint_state_bytes,
    planar_bytes,
)
from omni_humanoid_ros.node_main import run_node


class AccelerationLoopNode(LoopNode[AccelerationLoopConfig]):
    """Thin wrapper of :class:`acceleration_loop.AccelerationLoop`."""

    def __init__(self) -> None:
        super().__init__("acceleration_loop", AccelerationLoopConfig,
                         {"accel_ref": "velocity_rate_hz", "accel": "observer_rate_hz",
                          "odom": "observer_rate_hz"}, trigger="odom")
        yaw_measured = self.config.yaw_acceleration_feedback == "measured"
        self.loop = AccelerationLoop(
            self.kinematics, self.limits, self.config.accel_gain,
            measured_axes=(True, True, yaw_measured),
            windup_margin=self.config.windup_horizon_s * np.asarray(self.limits.max_acceleration))
        self.wheel_names = list(self.robot.base.wheel_names)
        self.was_stale = True
        self.cmd_pub = self.publisher(topics.WHEEL_CMD)
        self.acc_pub = self.publisher(topics.ACCEL_CMD)
        self.input("accel_ref", topics.ACCEL_REF, decode_planar)
        self.input("accel", topics.OBSERVER_ACCEL, decode_planar)
        self.input("odom", topics.OBSERVER_ODOM, decode_pose_velocity)

    def step(self, tick: Tick) -> None:
        pose, velocity_hat = tick.value("odom")
        if self.was_stale:
            # Resume from the observed motion rather than from a stale integrator.
            self.loop.reset(velocity_hat)
            self.was_stale = False
        accel_ref = tick.value("accel_ref")
        wheel_cmd, accel_cmd = self.loop.update(accel_ref, tick.value("accel"),
                                                float(pose[2]), tick.dt_s, velocity_hat)
        self.converged = ACCELERATION_CONVERGED.converged(accel_ref, accel_cmd)
        self._publish(tick, wheel_cmd, accel_cmd)

    def on_stale(self, tick: Tick) -> None:
        self.was_stale = True
        self.loop.reset()
        self._publish(tick, np.zeros(4), np.zeros(3))

    def _publish(self, tick: Tick, wheel_cmd: FloatArray, accel_cmd: FloatArray) -> None:
        self.acc_pub.publish(planar_bytes(tick.t_ns, accel_cmd))
        self.cmd_pub.publish(joint_state_bytes(tick.t_ns, self.wheel_names, velocity=wheel_cmd))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``acceleration_loop``."""
    return run_node(AccelerationLoopNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
