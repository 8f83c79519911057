"""plant: the PyBullet physics as a ROS node; it owns the simulated clock.

The node steps :class:`~omni_humanoid_sim.physics.MecanumPlant` with a fixed step and
publishes every output stamped with the physics time (rates in sim time, rounded to whole
steps; defaults at the 2 ms step):

* /clock (rosgraph_msgs/Clock): 50 Hz; the position and velocity loops and the PID wake for it;
* /sim/joint_states (JointState): wheels, trunk yaw, arm joints; position, velocity,
  effort (applied motor torque); 250 Hz;
* /sim/ground_truth (Odometry, ``odom`` -> ``base_link``): chassis pose, twist in
  base_link (REP-105), zero covariances; 250 Hz, so the IMU model can run at 250 Hz;
* /joint_states (JointState): every joint of the URDF, the rollers included, position and
  velocity; ``display_rate_hz`` (10 Hz);
* /robot_description (std_msgs/String, transient local): the URDF text, once at the start;
* /tf (truth tree, and the moving joints from each /joint_states) and /tf_static
  (``world -> odom``, the fixed frames) only where tf2_msgs
  is importable (:mod:`omni_humanoid_ros.tf`);
* /diagnostics (status ``plant``): achieved real-time factor, steps/s, rejected commands,
  the lockstep wait; every ``diagnostics_period`` s of wall time.

Free-running, sim time follows ``rtf`` times wall time (0: as fast as possible). In
lockstep (docs/lockstep.md) the plant also waits, before it steps on from a command tick
``t``, for the /wheel_cmd stamped ``t``; after ``lockstep_timeout_s`` of wall time without
it, it reports the wait on /diagnostics and ends with exit code 1
(:mod:`omni_humanoid_sim.lockstep_gate`). With ``lockstep_wait_for_recorder`` (the harness
sets it) it steps at most ``lockstep_recorder_window_s`` past the recorder's
/recorder/progress, so the recorder's queues hold every message; its /diagnostics then name
the recorder while it waits, and the same timeout applies. A lockstep run ends where its
scenario says (``end_goals``, ``end_after_last_goal_s``, ``end_time_s``;
:mod:`omni_humanoid_core.run_end`): the plant counts /goal_reached, takes the command of
the end's tick like any other, and then steps no more; its /diagnostics give the end
(``run_end_s``) at once.

/wheel_cmd (velocity targets for all four wheels, rad/s) and /arm_cmd (position targets
for any arm joints, rad) are checked by :mod:`omni_humanoid_sim.commands`; without a valid
wheel command for ``command_timeout`` s of sim time the wheels are driven to zero.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any, cast

from rclpy.parameter import Parameter
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from omni_humanoid_core import frames
from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_core.run_end import RunEnd
from omni_humanoid_core.stream_gate import PublisherGate
from omni_humanoid_core.ticks import NS_PER_S
from omni_humanoid_ros import cdr, tf, topics
from omni_humanoid_ros.conversions import stamp_to_s
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_sim.commands import (
    ArmCommandGate,
    Rejection,
    WheelCommandGate,
    rejection_values,
)
from omni_humanoid_sim.config import PlantNodeConfig
from omni_humanoid_sim.lockstep_gate import GateState, LockstepGate, RecorderGate
from omni_humanoid_sim.pacing import PaceMeter, Pacer, StepSchedule
from omni_humanoid_sim.physics import MecanumPlant
from omni_humanoid_sim.robot_model import build_urdf
from omni_humanoid_sim.truth_messages import (
    all_joint_states_bytes,
    ground_truth_bytes,
    joint_state_bytes,
)

#: Minimum wall time between two warnings about rejected commands (s).
WARN_THROTTLE_S = 1.0
#: Most physics steps taken in one wake, so commands are taken between batches.
MAX_STEPS_PER_WAKE = 25


class PlantNode(LeanNode):
    """Thin ROS wrapper of :class:`MecanumPlant`, the command gates, the step schedule and
    the lockstep gate."""

    def __init__(self) -> None:
        super().__init__("plant")
        # The plant owns the clock: its node clock must not wait for its own /clock (and
        # need not receive it). Every stamp it publishes is the physics time.
        self.set_parameters([Parameter("use_sim_time", value=False)])
        self.config = config = declare_config(PlantNodeConfig, self)
        self.lockstep = config.lockstep
        robot = load_robot_config(config.robot_config or None)
        self.plant = MecanumPlant(robot, config.settings)
        dt = self.plant.time_step_s
        self.wheels = WheelCommandGate(self.plant.wheel_names, config.command_timeout)
        # The publisher /wheel_cmd's stream started with (core.stream_gate).
        self.commander = PublisherGate(handover=config.publisher_handover_commands)
        self.arms = ArmCommandGate(self.plant.arm_joint_names, config.command_timeout)
        self.pacer = Pacer(dt, config.rtf, max_steps_per_call=MAX_STEPS_PER_WAKE)
        self.schedule = StepSchedule(
            dt, {"clock": config.clock_rate_hz, "joints": config.joint_state_rate_hz,
                 "truth": config.ground_truth_rate_hz, "display": config.display_rate_hz},
            command_rate_hz=config.lockstep_command_rate_hz if config.lockstep else None)
        self.clock_pub = self.publisher(topics.CLOCK)
        self.joint_pub = self.publisher(topics.SIM_JOINT_STATES)
        self.truth_pub = self.publisher(topics.GROUND_TRUTH)
        self.display_pub = self.publisher(topics.JOINT_STATES)
        urdf = build_urdf(robot)
        self.publisher(topics.ROBOT_DESCRIPTION).publish(String(data=urdf))
        self.joint_frames = JointFrames.from_urdf(urdf)
        self.tf = tf.TfPublisher(self, static=True)
        self.tf.publish_static(tf.static_tf_bytes(0, robot, config.settings.initial_pose))
        self.base_height_m = frames.base_height_m(robot)
        self.wheel_sub = self.subscribe(topics.WHEEL_CMD, self._on_wheel_cmd, polled=True,
                                        raw=True)
        self.subscribe(topics.ARM_CMD, self._on_arm_cmd, polled=True)
        self.gate = LockstepGate(config.lockstep_timeout_s)
        self.recorder_gate: RecorderGate | None = None
        self.progress_sub: Subscription | None = None
        if config.lockstep and config.lockstep_wait_for_recorder:
            self.recorder_gate = RecorderGate(config.lockstep_recorder_window_s,
                                              config.lockstep_timeout_s)
            self.progress_sub = self.subscribe(topics.RECORDER_PROGRESS, self._on_progress,
                                               polled=True, raw=True)
        self.run_end = config.run_end() if config.lockstep else RunEnd(0, 0.0, 0.0)
        #: The stamp the run ended at (ns), once the plant stopped there.
        self.ended_ns: int | None = None
        if self.run_end.goals > 0:
            self.subscribe(topics.GOAL_REACHED, self._on_goal_reached, polled=True, raw=True)
        self.pace = PaceMeter(dt, config.rtf, wall_s=time.monotonic())
        self.diagnostics = DiagnosticsReporter(
            self, self._report, stamp_ns=lambda: self.schedule.stamp_ns(self.plant.step_count),
            period_s=config.diagnostics_period, hardware_id="pybullet")
        self._publish_outputs()  # the start state, stamp 0
        self.get_logger().info(
            f"plant: step {dt * 1e3:.3f} ms, rtf {config.rtf}, "
            f"{robot.base.rollers_per_wheel} rollers per wheel, start pose "
            f"{config.settings.initial_pose}" + (", lockstep" if config.lockstep else ""))

    # -- commands ---------------------------------------------------------------------
    def _on_wheel_cmd(self, data: bytes, info: dict[str, Any]) -> None:
        try:
            msg = cdr.decode_joint_state(data)
        except ValueError:
            self.wheels.rejected[Rejection.LENGTH_MISMATCH] += 1
            self._warn_rejected("/wheel_cmd", Rejection.LENGTH_MISMATCH)
            return
        foreign = not self.commander.admit(info.get("publication_sequence_number"))
        rejection = self.wheels.submit(msg.name, msg.velocity, msg.stamp_ns / NS_PER_S,
                                       self.plant.time_s, foreign=foreign)
        if rejection is not None:
            self._warn_rejected("/wheel_cmd", rejection)
        else:
            self.gate.command(msg.stamp_ns)

    def _on_goal_reached(self, data: bytes) -> None:
        try:
            self.run_end.reached(cdr.header_stamp_ns(data))
        except ValueError as exc:
            self.get_logger().warning(f"ignored a /goal_reached: {exc}")

    def _on_progress(self, data: bytes) -> None:
        if self.recorder_gate is None:
            return
        try:
            self.recorder_gate.progress(cdr.header_stamp_ns(data))
        except ValueError as exc:
            self.get_logger().warning(f"ignored a /recorder/progress: {exc}")

    def _on_arm_cmd(self, msg: JointState) -> None:
        result = self.arms.submit(list(msg.name), list(msg.position),
                                  stamp_to_s(msg.header.stamp), self.plant.time_s)
        if isinstance(result, Rejection):
            self._warn_rejected("/arm_cmd", result)
        else:
            self.plant.set_arm_targets(result)

    def _warn_rejected(self, topic: str, rejection: Rejection) -> None:
        self.get_logger().warning(f"rejected a {topic} command: {rejection.value}",
                                  throttle_duration_sec=WARN_THROTTLE_S)

    # -- stepping ---------------------------------------------------------------------
    def waiting_on(self) -> Iterable[Subscription]:
        waited = [self.wheel_sub] if self.gate.waiting_for_ns is not None else []
        if self.recorder_gate is not None and self.recorder_gate.waiting_for_ns is not None:
            waited.append(cast("Subscription", self.progress_sub))
        return waited

    def wake_at_s(self) -> float | None:
        if self.ended_ns is not None:
            return None
        deadline = self.gate.deadline_s()
        if deadline is not None:
            return deadline
        if self.recorder_gate is not None and self.recorder_gate.deadline_s() is not None:
            return self.recorder_gate.deadline_s()
        # Wake when the next output is due, not at every physics step: the steps between
        # two outputs run together (their command is the one taken at this wake).
        next_s = self.schedule.next_event_step(self.plant.step_count) * self.plant.time_step_s
        due = self.pacer.wall_time_of(next_s)
        return time.monotonic() if due is None else due

    def on_wake(self, now_s: float) -> None:
        if self.ended_ns is not None:
            return
        steps = self.pacer.steps_due(now_s, self.plant.time_s)
        for _ in range(steps):
            if not self._command_in(now_s) or self._at_end() or not self._recorder_in(now_s):
                return
            self.plant.set_wheel_rates(self.wheels.rates(self.plant.time_s))
            self.plant.step()
            self._publish_outputs()

    def _command_in(self, now_s: float) -> bool:
        """Lockstep: the command of this tick has arrived (else wait, or give up)."""
        state = self.gate.check(self.schedule.command_stamp_ns(self.plant.step_count), now_s)
        if state is GateState.STARTING:  # not started: the chain is still coming up
            self.get_logger().info("lockstep: waiting for the first /wheel_cmd (the run "
                                   "starts with the first goal)", throttle_duration_sec=10.0)
        elif state is GateState.STALLED:
            self.get_logger().error(self.gate.fault)
            self.diagnostics.publish()
            self.exit_code = 1
        return state is GateState.OPEN

    def _recorder_in(self, now_s: float) -> bool:
        """Lockstep with the recorder: the next step stays within its window (else wait,
        or give up)."""
        if self.recorder_gate is None:
            return True
        state = self.recorder_gate.check(self.schedule.stamp_ns(self.plant.step_count + 1),
                                         now_s)
        if state is GateState.STALLED:
            self.get_logger().error(self.recorder_gate.fault)
            self.diagnostics.publish()
            self.exit_code = 1
        return state is GateState.OPEN

    def _at_end(self) -> bool:
        """The run ends at this step (its command, if one is due, has come): stop."""
        stamp = self.schedule.stamp_ns(self.plant.step_count)
        end = self.run_end.end_ns
        if end is None or stamp < end:
            return False
        self.ended_ns = stamp
        late = f" (learned {(stamp - end) / 1e9:.3f} s late)" if stamp > end else ""
        self.get_logger().info(f"run end at {stamp / 1e9:.3f} s: {self.run_end.reason}{late}; "
                               "the plant steps no more")
        self.diagnostics.publish()
        return True

    def _publish_outputs(self) -> None:
        count = self.plant.step_count
        stamp = self.schedule.stamp_ns(count)
        outputs = self.schedule.outputs(count)
        if "clock" in outputs:
            self.clock_pub.publish(cdr.encode_clock(stamp))
        if "joints" in outputs or "truth" in outputs:
            state = self.plant.state()
            if "joints" in outputs:
                self.joint_pub.publish(joint_state_bytes(state, stamp))
            if "truth" in outputs:
                truth = ground_truth_bytes(state, stamp)
                self.truth_pub.publish(truth)
                if self.tf.enabled:
                    self.tf.publish(tf.truth_tf_bytes(truth, self.base_height_m))
        if "display" in outputs:
            display = all_joint_states_bytes(self.plant, stamp)
            self.display_pub.publish(display)
            if self.tf.enabled:
                self.tf.publish(tf.joint_tf_bytes(display, self.joint_frames))

    def _report(self) -> Report:
        """The plant's part of its /diagnostics: pacing, lockstep and rejected commands
        (which do not change the level)."""
        pace = self.pace.read(time.monotonic(), self.plant.step_count)
        waited = self.gate.waiting_for_ns
        waiting_for = "" if waited is None else f"/wheel_cmd {waited / 1e9:.3f} s"
        recorder: dict[str, str] = {}
        gate = self.recorder_gate
        if gate is not None:
            now = time.monotonic()
            if gate.waiting_for_ns is not None:
                taken = "" if gate.progress_ns is None else f" {gate.progress_ns / 1e9:.3f} s"
                waiting_for = (f"recorder: {topics.RECORDER_PROGRESS.name}{taken}, to step to "
                               f"{gate.waiting_for_ns / 1e9:.3f} s")
            recorder = {
                "recorder_progress_s": ("" if gate.progress_ns is None
                                        else f"{gate.progress_ns / 1e9:.3f}"),
                "recorder_waits": str(gate.waits),
                "recorder_wait_s": f"{gate.waited_s(now):.3f}"}
        commanders = self.count_publishers(topics.WHEEL_CMD.name)
        return Report(values={
            "real_time_factor": f"{pace.real_time_factor:.3f}",
            "target_real_time_factor": f"{self.config.rtf:.3f}",
            "steps_per_s": f"{pace.steps_per_s:.1f}",
            "sim_time_s": f"{self.plant.time_s:.3f}",
            "lockstep": str(self.config.lockstep).lower(),
            "run_end_s": "" if self.ended_ns is None else f"{self.ended_ns / 1e9:.3f}",
            "lockstep_waiting_for": waiting_for,
            **recorder,
            "wheel_command_timed_out": str(self.wheels.timed_out(self.plant.time_s)).lower(),
            f"{topics.WHEEL_CMD.name} publishers": str(commanders),
            "wheel_publisher_handovers": str(self.commander.handovers),
            **rejection_values(self.wheels, self.arms),
        }, fault=self.gate.fault or (gate.fault if gate is not None else ""),
            warning="; ".join(filter(None, (
            f"real-time factor {pace.real_time_factor:.2f} below target" if pace.slow else "",
            f"{commanders} publishers on {topics.WHEEL_CMD.name} (only the first one's "
            "commands are used)" if commanders > 1 else ""))))

    def destroy_node(self) -> None:
        """Close the physics client, then the node."""
        self.plant.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of ``plant``."""
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
