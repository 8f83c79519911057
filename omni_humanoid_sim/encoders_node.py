"""encoders: wheel encoder model on the true joint states (eq 18).

Subscribes /sim/joint_states and publishes /encoders (JointState of the four wheels,
``position`` only: angles 2 pi eta / R from the integer pulse count eta; ``velocity`` is
left empty because the observer differentiates the angles, eqs 19-20). The output is
stamped with the joint-state sample's sim time and decimated to ``rate_hz``; a dropped
sample is published with no positions, which JointState reads as "not measured". Defaults are
the "default sensor noise" of config/sensors.yaml; ``noise_free:=true`` switches the
missed pulses and dropouts off. /diagnostics (every second of wall time): samples published
and dropped out, the input's silence and rejected inputs. The service ``~/reset_counters``
(std_srvs/Trigger) zeroes the pulse counters, as a driver restart does: the observer must
re-baseline, not integrate the jump. The model is :class:`sensor_models.EncoderModel`.
"""

from __future__ import annotations

from std_srvs.srv import Trigger

from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_core.ticks import NS_PER_S
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import joint_state_bytes, named_values
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report, Silence
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_sim.config import EncodersConfig
from omni_humanoid_sim.sensor_models import (
    ENCODER_STREAM,
    EncoderModel,
    SampleDecimator,
    make_rng,
)


class EncodersNode(LeanNode):
    """Thin wrapper of :class:`EncoderModel`."""

    def __init__(self) -> None:
        super().__init__("encoders")
        self.drop_clock()  # every output carries its input's stamp
        self.config = declare_config(EncodersConfig, self)
        self.lockstep = self.config.lockstep
        self.wheel_names = list(load_robot_config(self.config.robot_config or None)
                                .base.wheel_names)
        self.model = EncoderModel(self.config.pulses_per_rev, len(self.wheel_names),
                                  self.config.noise, make_rng(self.config.seed, ENCODER_STREAM))
        self.decimator = SampleDecimator(self.config.rate_hz)
        self.pub = self.publisher(topics.ENCODERS)
        self.subscribe(topics.SIM_JOINT_STATES, self._on_joints, raw=True)
        self.published = self.dropouts = 0
        self.last_stamp_ns = 0
        self.diagnostics = DiagnosticsReporter(
            self, lambda: Report({"published": str(self.published),
                                  "dropouts": str(self.dropouts)}),
            inputs=[Silence.of_topic(topics.SIM_JOINT_STATES.name)],
            stamp_ns=lambda: self.last_stamp_ns)
        self.create_service(Trigger, "~/reset_counters", self._reset_counters)
        self.get_logger().info(f"encoders: R = {self.config.pulses_per_rev}, "
                               f"{self.config.rate_hz} Hz, {self.config.noise}")

    def _on_joints(self, data: bytes) -> None:
        name = topics.SIM_JOINT_STATES.name
        self.diagnostics.received(name)
        try:
            msg = cdr.decode_joint_state(data)
            if not self.decimator.due(msg.stamp_ns / NS_PER_S):
                return
            true_angles = named_values(msg.name, msg.position, self.wheel_names)
        except ValueError as exc:
            self.diagnostics.count(name, "malformed")
            self.get_logger().warning(f"bad {name}: {exc}", throttle_duration_sec=1.0)
            return
        angles = self.model.measure(true_angles)
        self.last_stamp_ns = msg.stamp_ns
        self.published += 1
        self.dropouts += angles is None
        # A dropout is published without positions (sensor_msgs/JointState: "not
        # measured"), so a consumer knows the sample of this stamp is lost, not late.
        self.pub.publish(joint_state_bytes(msg.stamp_ns, self.wheel_names,
                                           position=() if angles is None else angles))


    def _reset_counters(self, _request: Trigger.Request, response: Trigger.Response
                        ) -> Trigger.Response:
        self.model.reset_counters()
        self.get_logger().warning("encoder counters reset to 0 (~/reset_counters)")
        response.success, response.message = True, "counters reset to 0"
        return response


def main(args: list[str] | None = None) -> int:
    """Entry point of ``encoders``."""
    return run_node(EncodersNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
