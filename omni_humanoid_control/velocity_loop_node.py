"""velocity_loop: Prop. 6 step 2 (eq 39) and Table 1 feedback 2, the middle-rate loop.

Subscribes /cascade/wheel_rate_ref and, with ``reference_trajectory``, /cascade/reference
(from position_loop: the reference's velocity change and acceleration at this tick are
fed forward) and /observer/odom; publishes
/cascade/velocity_ref (TwistStamped in odom: u'_{t+1}) and /cascade/accel_ref
(AccelStamped in odom: u''_{t+1}) for the acceleration loop. The math is
``velocity_loop.VelocityLoop``.
"""

from __future__ import annotations

import numpy as np

from omni_humanoid_control.config import LoopConfig, VelocityLoopConfig
from omni_humanoid_control.loop_node import LoopNode
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.reference import ReferenceSamples
from omni_humanoid_core.ticks import Tick
from omni_humanoid_core.velocity_loop import VELOCITY_CONVERGED, VelocityLoop
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import (
    decode_pose_velocity,
    named_values,
    planar_bytes,
)
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.reference_msg import decode_reference


def _producers(config: LoopConfig) -> dict[str, str]:
    """The inputs and their producers' rates (the reference only when it is on)."""
    inputs = {"wheel_rate_ref": "position_rate_hz", "odom": "observer_rate_hz"}
    if config.reference_trajectory:
        inputs["reference"] = "position_rate_hz"
    return inputs


class VelocityLoopNode(LoopNode[VelocityLoopConfig]):
    """Thin wrapper of :class:`velocity_loop.VelocityLoop`."""

    def __init__(self) -> None:
        super().__init__("velocity_loop", VelocityLoopConfig, _producers)
        self.loop = VelocityLoop(self.kinematics, self.limits, self.config.horizon_s,
                                 self.config.form)
        self.wheel_names = list(self.robot.base.wheel_names)
        self.vel_pub = self.publisher(topics.VELOCITY_REF)
        self.acc_pub = self.publisher(topics.ACCEL_REF)
        self.input("wheel_rate_ref", topics.WHEEL_RATE_REF, self._rate_ref)
        self.input("odom", topics.OBSERVER_ODOM, decode_pose_velocity)
        if self.config.reference_trajectory:
            self.input("reference", topics.REFERENCE, decode_reference)

    def _rate_ref(self, data: bytes) -> tuple[int, FloatArray]:
        msg = cdr.decode_joint_state(data)
        return msg.stamp_ns, named_values(msg.name, msg.velocity, self.wheel_names, "velocity")

    def step(self, tick: Tick) -> None:
        pose, velocity_hat = tick.value("odom")
        dv, a_ff = self._feed_forward(tick)
        velocity_ref, accel_ref = self.loop.update(tick.value("wheel_rate_ref"),
                                                   velocity_hat, float(pose[2]), dv, a_ff,
                                                   tick.dt_s)
        self.converged = VELOCITY_CONVERGED.converged(velocity_ref, velocity_hat)
        self._publish(tick, velocity_ref, accel_ref)

    def _feed_forward(self, tick: Tick) -> tuple[FloatArray | None, FloatArray | None]:
        """The reference's velocity change and acceleration at this tick, from the
        reference published with the wheel-rate reference in use (same stamp; a brake
        sent between ticks has no reference of its own tick: no feed-forward)."""
        reference, rate_ref = tick.inputs.get("reference"), tick.inputs["wheel_rate_ref"]
        if reference is None or rate_ref is None or reference[0] != rate_ref[0]:
            return None, None
        samples: ReferenceSamples = reference[1]
        return samples.feed_forward((tick.t_ns - reference[0]) / 1e9,
                                    self.config.reference_lead_s)

    def on_stale(self, tick: Tick) -> None:
        # Stop: a zero velocity reference, braking within the acceleration limits.
        odom = tick.inputs["odom"]
        accel_ref = np.zeros(3)
        if odom is not None:
            pose, velocity_hat = odom[1]
            _, accel_ref = self.loop.update(self.kinematics.inverse(np.zeros(3)), velocity_hat,
                                            float(pose[2]), dt=tick.dt_s)
        self._publish(tick, np.zeros(3), accel_ref)

    def _publish(self, tick: Tick, velocity_ref: FloatArray, accel_ref: FloatArray) -> None:
        self.vel_pub.publish(planar_bytes(tick.t_ns, velocity_ref))
        self.acc_pub.publish(planar_bytes(tick.t_ns, accel_ref))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``velocity_loop``."""
    return run_node(VelocityLoopNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
