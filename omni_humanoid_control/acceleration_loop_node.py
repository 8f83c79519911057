"""acceleration_loop: Prop. 7 (eqs 44-45), feedback 3 and step 5: the fastest loop.

Subscribes /cascade/accel_ref (from velocity_loop), /observer/accel and /observer/odom;
publishes /cascade/accel_cmd (AccelStamped in odom: u''_{t+1} of step 4) and /wheel_cmd
(JointState velocity: Phi'_{t+1} of step 5, rad/s). When an input is stale the wheels
are commanded to zero and the loop state is reset. The math is
``cascade.AccelerationLoop``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from omni_humanoid_control.loop_config import LoopConfig
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_core.cascade import ACCELERATION_CONVERGED, AccelerationLoop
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
from omni_humanoid_ros.params import ParameterError, param

#: The values of ``yaw_acceleration_feedback``.
YAW_ACCELERATION_FEEDBACK = ("command", "measured")


@dataclass(frozen=True, kw_only=True)
class AccelerationLoopConfig(LoopConfig):
    """acceleration_loop's parameters (its own and the shared loop ones)."""

    accel_gain: float = param(
        0.1, "Relaxation of step 3's successive approximation (eq 44); 1 is literal. "
        "Low, because the accelerometer feedback carries the rollers' vibration; the "
        "acceleration follows its reference with a time constant of about 4 ms / gain.",
        0.001, 1.0)
    yaw_acceleration_feedback: str = param(
        "command", "u''_hat of step 3 (eq 44) for yaw, which the IMU does not measure "
        "(/observer/accel's yaw is 0): 'command' takes the loop's own previous command, "
        "'measured' the published 0 (Table 1 as printed: the integrator never closes).")
    windup_horizon_s: float = param(
        0.125, "Anti-wind-up: the integrated velocity command stays within max_acceleration "
        "x this of the observed velocity, so a plant that does not follow (e.g. before its "
        "/wheel_cmd subscription has matched) cannot wind it up into a lurch. 0.1 m/s with "
        "the default limits; normal runs stay within 0.025 m/s and 0.05 rad/s of it.",
        0.01, 10.0)

    def __post_init__(self) -> None:
        if self.yaw_acceleration_feedback not in YAW_ACCELERATION_FEEDBACK:
            raise ParameterError("yaw_acceleration_feedback must be 'command' or 'measured', "
                                 f"got {self.yaw_acceleration_feedback!r}")
        super().__post_init__()

    @property
    def loop_rate_hz(self) -> float:
        """The acceleration loop's rate."""
        return self.acceleration_rate_hz


class AccelerationLoopNode(LoopNode[AccelerationLoopConfig]):
    """Thin wrapper of :class:`cascade.AccelerationLoop`."""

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
