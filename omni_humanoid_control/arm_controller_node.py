"""arm_controller: Prop. 1 (eq 6) drives each 3-joint arm to a Cartesian target.

Subscribes /arm_target (PointStamped; ``header.frame_id`` names the arm by its URDF base
link, ``left_arm_base_link`` or ``right_arm_base_link``: the shoulder frame, x forward,
z up, so the arm's plane is x-z and ``point.y`` must be 0). On a new target, the Prop. 1
law is iterated from the measured joint angles (``arm_motion.solve_arm_target``, through
the gear trains of Def. 1) to the joint angles that put the hand on the target; the node
then publishes /arm_cmd (JointState positions) at ``rate_hz`` of sim time (waking for
/clock only while an arm moves), moving every joint towards them at the arm's joint speed
limit, until /sim/joint_states shows the arm there. The math is
``arm_motion.ArmMotion``.

A target out of reach, off the arm's plane, non-finite, or for an unknown arm is
rejected with a logged reason and the previous target is kept. /sim/joint_states
(250 Hz) is subscribed only while an arm is moving.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState

from omni_humanoid_control.config import ArmControllerConfig
from omni_humanoid_core import frames
from omni_humanoid_core.arm_motion import ArmMotion, ArmTargetRejectedError
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import joint_values
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report, Silence
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.runtime import LeanNode


class ArmControllerNode(LeanNode):
    """Thin wrapper of :class:`arm_motion.ArmMotion`, ticking on /clock while an arm moves."""

    def __init__(self) -> None:
        super().__init__("arm_controller")
        self.config = config = declare_config(ArmControllerConfig, self)
        self.lockstep = config.lockstep  # the plant's /arm_cmd subscription is lockstep QoS
        arm = load_robot_config(config.robot_config or None).arms
        self.motion = ArmMotion(arm, gain=config.gain, damping_m=config.damping_m,
                                plane_tolerance_m=config.plane_tolerance_m,
                                arrived_rad=config.arrived_rad)
        self.measured: dict[str, FloatArray] = {}
        self._joints_sub: Subscription | None = None
        self._last_tick_ns: int | None = None
        self.pub = self.publisher(topics.ARM_CMD)
        self.subscribe(topics.ARM_TARGET, self._on_target)
        self.diagnostics = DiagnosticsReporter(
            self, lambda: Report({"moving": str(self.motion.moving).lower()}),
            inputs=[Silence.of_topic(topics.ARM_TARGET.name),
                    Silence.of_topic(topics.SIM_JOINT_STATES.name)],
            expected=lambda: [topics.SIM_JOINT_STATES.name] if self.motion.moving else [])

    def _on_target(self, msg: PointStamped) -> None:
        p = msg.point
        self.diagnostics.received(topics.ARM_TARGET.name)
        try:
            arm = frames.arm_for_frame(msg.header.frame_id, self.motion.arm.names)
            goal = self.motion.set_target(arm, (p.x, p.y, p.z), self.measured.get(arm))
        except (ArmTargetRejectedError, frames.FrameError) as exc:
            self.diagnostics.count(topics.ARM_TARGET.name, "rejected")
            self.get_logger().error(f"/arm_target rejected: {exc}")
            return
        if self._joints_sub is None:
            self._joints_sub = self.subscribe(topics.SIM_JOINT_STATES, self._on_joints,
                                              polled=True)
        self.get_logger().info(
            f"{arm} target ({p.x:.3f}, {p.z:.3f}) m accepted: joints "
            f"{np.round(goal, 3).tolist()} rad")

    def _on_joints(self, msg: JointState) -> None:
        self.diagnostics.received(topics.SIM_JOINT_STATES.name)
        for arm in self.motion.arm.names:
            try:
                self.measured[arm] = joint_values(msg, self.motion.arm.joint_names(arm))
            except ValueError:
                continue

    def waiting_on(self) -> Iterable[Subscription]:
        # While an arm moves, wake for /clock (the command rate's ticks); else for targets.
        clock = self.clock_subscription()
        waited = super().waiting_on()
        return [*waited, clock] if self.motion.moving and clock is not None else waited

    def wake_at_s(self) -> float | None:
        # Without sim time (use_sim_time false) the commands follow the wall clock.
        if self.motion.moving and self.clock_subscription() is None:
            return time.monotonic() + 1.0 / self.config.rate_hz
        return None

    def on_wake(self, now_s: float) -> None:
        now_ns = self.get_clock().now().nanoseconds
        period_ns = round(1e9 / self.config.rate_hz)
        last = self._last_tick_ns
        if last is not None and now_ns - last < period_ns:
            return
        self._last_tick_ns = now_ns
        if last is None or not self.motion.moving:
            return
        command = self.motion.step(self.measured, (now_ns - last) / 1e9)
        for arm, (x, z) in command.arrived:
            self.get_logger().info(f"{arm} arrived: hand at ({x:.4f}, {z:.4f}) m")
        if command.joint_names:
            msg = JointState(name=list(command.joint_names),
                             position=list(command.positions_rad))
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub.publish(msg)
        if not self.motion.moving and self._joints_sub is not None:
            self.destroy_subscription(self._joints_sub)
            self._joints_sub = None


def main(args: list[str] | None = None) -> int:
    """Entry point of ``arm_controller``."""
    return run_node(ArmControllerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
