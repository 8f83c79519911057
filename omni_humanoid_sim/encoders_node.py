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

from dataclasses import dataclass

from std_srvs.srv import Trigger

from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_core.ticks import NS_PER_S
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import joint_state_bytes, named_values
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report, Silence
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import LockstepParam, RobotConfigParam, param
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_sim.sensor_models import (
    ENCODER_STREAM,
    EncoderModel,
    EncoderNoise,
    SampleDecimator,
    make_rng,
)


@dataclass(frozen=True, kw_only=True)
class EncodersConfig(LockstepParam, RobotConfigParam):
    """The encoders node's parameters (config/sensors.yaml)."""

    pulses_per_rev: int = param(2048, "Encoder pulses per wheel revolution, R (eq 18).",
                                1, 10_000_000)
    rate_hz: float = param(
        250.0, "/encoders rate in sim time (Hz); at most the joint-state rate.", 1.0, 10000.0)
    missed_pulse_probability: float = param(
        0.001, "Probability that a pulse is not counted.", 0.0, 0.5)
    dropout_probability: float = param(
        0.002, "Probability that a sample is not published.", 0.0, 0.5)
    seed: int = param(0, "Seed of the noise generator.", 0, 2**31 - 1)
    noise_free: bool = param(
        False, "True: no missed pulses and no dropouts (quantisation only).")

    def __post_init__(self) -> None:
        _ = self.noise  # validates the noise at start-up

    @property
    def noise(self) -> EncoderNoise:
        """The noise model (none if ``noise_free``)."""
        if self.noise_free:
            return EncoderNoise()
        return EncoderNoise(missed_pulse_probability=self.missed_pulse_probability,
                            dropout_probability=self.dropout_probability)


class EncodersNode(LeanNode):
    """Thin wrapper of :class:`EncoderModel`."""

    def __init__(self) -> None:
        super().__init__("encoders")
        self.drop_clock()  # every output carries its input's stamp
        self.config = EncodersConfig.declare(self)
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
