"""plant: the PyBullet physics as a ROS node; it owns the simulated clock.

The node steps :class:`~omni_humanoid_sim.physics.MecanumPlant` on a wall-clock (steady)
timer, paced so that sim time runs at ``rtf`` times wall time (``rtf`` = 0: as fast as
possible), and publishes /clock itself; its own timers never use sim time. Every header
stamp is the physics time of the sample. Output rates are in sim time and rounded to a
whole number of physics steps (defaults at the 2 ms step):

* /clock (rosgraph_msgs/Clock): every step, 500 Hz;
* /sim/joint_states (JointState): wheels, trunk yaw, arm joints; position, velocity,
  effort (applied motor torque); 250 Hz;
* /sim/ground_truth (Odometry, ``odom`` -> ``base_link``): chassis pose, twist in
  base_link (REP-105), zero covariances; 250 Hz, so the IMU model can run at 250 Hz;
* /diagnostics (status ``plant``): achieved real-time factor, steps/s, rejected commands;
  every ``diagnostics_period`` s of wall time.

Subscribes /wheel_cmd (velocity targets for all four wheels, rad/s) and /arm_cmd
(position targets for any arm joints, rad); see :mod:`omni_humanoid_sim.commands` for
what is rejected. Without a valid wheel command for ``command_timeout`` s of sim time the
wheels are driven to zero.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from omni_humanoid_control.core.robot_config import load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import s_to_stamp, stamp_to_s
from omni_humanoid_ros.diagnostics import Level, diagnostic_array
from omni_humanoid_ros.node_main import run_node
from omni_humanoid_ros.params import ParameterError, RobotConfigParam, param
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_sim.commands import ArmCommandGate, Rejection, WheelCommandGate
from omni_humanoid_sim.pacing import Pacer, steps_per_sample
from omni_humanoid_sim.physics import MecanumPlant, PlantSettings, PlantState

_DEFAULTS = PlantSettings()

#: Minimum wall time between two warnings about rejected commands (s).
WARN_THROTTLE_S = 1.0


@dataclass(frozen=True, kw_only=True)
class PlantNodeConfig(RobotConfigParam):
    """The plant node's parameters (config/plant.yaml); physics defaults are PlantSettings'."""

    time_step: float = param(
        _DEFAULTS.time_step_s,
        "Fixed physics step (s); 1/500 keeps 4x real time (docs/plant.md).", 1e-4, 0.01)
    solver_iterations: int = param(
        _DEFAULTS.solver_iterations, "Constraint-solver iterations per step (docs/plant.md).",
        1, 200)
    rtf: float = param(1.0, "Real-time factor to pace sim time at; 0 = as fast as possible.",
                       0.0, 100.0)
    clock_rate_hz: float = param(
        250.0, "/clock rate in sim time (Hz); the fastest sim-time timer (the 250 Hz "
        "acceleration loop) cannot fire faster.", 1.0, 10000.0)
    joint_state_rate_hz: float = param(
        250.0, "/sim/joint_states rate in sim time (Hz).", 1.0, 10000.0)
    ground_truth_rate_hz: float = param(
        250.0, "/sim/ground_truth rate in sim time (Hz).", 1.0, 10000.0)
    command_timeout: float = param(
        0.2, "Sim time (s) without a valid /wheel_cmd before the wheels stop; also the "
        "accepted stamp window around sim time.", 0.01, 10.0)
    initial_pose: tuple[float, ...] = param(
        _DEFAULTS.initial_pose, "Start pose in odom: [x m, y m, yaw rad].")
    ground_friction: float = param(_DEFAULTS.ground_friction, "Floor friction coefficient.",
                                   0.01, 10.0)
    gravity: float = param(_DEFAULTS.gravity_m_s2, "Gravity magnitude (m/s^2).", 0.0, 100.0)
    diagnostics_period: float = param(1.0, "Wall time between /diagnostics (s).", 0.1, 60.0)

    def __post_init__(self) -> None:
        pose = self.initial_pose
        if len(pose) != 3 or not all(map(math.isfinite, pose)):
            raise ParameterError(f"initial_pose must be [x, y, yaw], finite, got {list(pose)}")
        _ = self.settings  # validates the physics settings at start-up

    @property
    def settings(self) -> PlantSettings:
        """The physics settings."""
        x, y, yaw = (float(v) for v in self.initial_pose)
        return PlantSettings(time_step_s=self.time_step, solver_iterations=self.solver_iterations,
                             ground_friction=self.ground_friction, gravity_m_s2=self.gravity,
                             initial_pose=(x, y, yaw))


class PlantNode(Node):
    """Thin ROS wrapper of :class:`MecanumPlant` and the command gates."""

    def __init__(self) -> None:
        super().__init__("plant")
        # The plant owns the clock: its node clock must not wait for its own /clock (and
        # need not receive it). Every stamp it publishes is the physics time.
        self.set_parameters([Parameter("use_sim_time", value=False)])
        self.config = PlantNodeConfig.declare(self)
        robot = load_robot_config(self.config.robot_config or None)
        self.plant = MecanumPlant(robot, self.config.settings)
        dt = self.plant.time_step_s
        self.wheels = WheelCommandGate(self.plant.wheel_names, self.config.command_timeout)
        self.arms = ArmCommandGate(self.plant.arm_joint_names, self.config.command_timeout)
        self.pacer = Pacer(dt, self.config.rtf)
        self.every = {
            "clock": steps_per_sample(self.config.clock_rate_hz, dt),
            "joints": steps_per_sample(self.config.joint_state_rate_hz, dt),
            "truth": steps_per_sample(self.config.ground_truth_rate_hz, dt),
        }
        self.clock_pub = self.create_publisher(ClockMsg, topics.CLOCK.name,
                                               profile_for(topics.CLOCK.qos))
        self.joint_pub = self.create_publisher(JointState, topics.SIM_JOINT_STATES.name,
                                               profile_for(topics.SIM_JOINT_STATES.qos))
        self.truth_pub = self.create_publisher(Odometry, topics.GROUND_TRUTH.name,
                                               profile_for(topics.GROUND_TRUTH.qos))
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                              profile_for(topics.DIAGNOSTICS.qos))
        self.create_subscription(JointState, topics.WHEEL_CMD.name, self._on_wheel_cmd,
                                 profile_for(topics.WHEEL_CMD.qos))
        self.create_subscription(JointState, topics.ARM_CMD.name, self._on_arm_cmd,
                                 profile_for(topics.ARM_CMD.qos))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_diag = (time.monotonic(), 0)
        self._publish_clock()
        self.create_timer(self.pacer.period_s(), self._tick, clock=steady)
        self.create_timer(self.config.diagnostics_period, self._publish_diagnostics,
                          clock=steady)
        self.get_logger().info(
            f"plant: step {dt * 1e3:.3f} ms, rtf {self.config.rtf}, "
            f"{robot.base.rollers_per_wheel} rollers per wheel, start pose "
            f"{self.config.settings.initial_pose}")

    # -- commands ---------------------------------------------------------------------
    def _on_wheel_cmd(self, msg: JointState) -> None:
        rejection = self.wheels.submit(list(msg.name), list(msg.velocity),
                                       stamp_to_s(msg.header.stamp), self.plant.time_s)
        if rejection is not None:
            self._warn_rejected("/wheel_cmd", rejection)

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
    def _tick(self) -> None:
        try:
            self._step_due()
        except Exception:
            if self.context.ok():
                raise
            # Shut down (SIGINT/SIGTERM) while publishing: not an error.

    def _step_due(self) -> None:
        for _ in range(self.pacer.steps_due(time.monotonic(), self.plant.time_s)):
            self.plant.set_wheel_rates(self.wheels.rates(self.plant.time_s))
            self.plant.step()
            count = self.plant.step_count
            if count % self.every["clock"] == 0:
                self._publish_clock()
            publish_joints = count % self.every["joints"] == 0
            publish_truth = count % self.every["truth"] == 0
            if publish_joints or publish_truth:
                state = self.plant.state()
                if publish_joints:
                    self.joint_pub.publish(_joint_state_msg(state))
                if publish_truth:
                    self.truth_pub.publish(_odometry_msg(state))

    def _publish_clock(self) -> None:
        self.clock_pub.publish(ClockMsg(clock=s_to_stamp(self.plant.time_s)))

    def _publish_diagnostics(self) -> None:
        wall, steps = time.monotonic(), self.plant.step_count
        wall0, steps0 = self._last_diag
        self._last_diag = (wall, steps)
        steps_per_s = (steps - steps0) / max(wall - wall0, 1e-9)
        achieved = steps_per_s * self.plant.time_step_s
        slow = self.config.rtf > 0.0 and achieved < 0.9 * self.config.rtf
        rejected = {f"rejected_wheel_{r.value}": n for r, n in self.wheels.rejected.items()}
        rejected |= {f"rejected_arm_{r.value}": n for r, n in self.arms.rejected.items()}
        values = {
            "real_time_factor": f"{achieved:.3f}",
            "target_real_time_factor": f"{self.config.rtf:.3f}",
            "steps_per_s": f"{steps_per_s:.1f}",
            "sim_time_s": f"{self.plant.time_s:.3f}",
            "wheel_command_timed_out": str(self.wheels.timed_out(self.plant.time_s)).lower(),
            "rejected_commands": str(sum(rejected.values())),
            **{key: str(n) for key, n in sorted(rejected.items())},
        }
        message = f"real-time factor {achieved:.2f} below target" if slow else "ok"
        self.diag_pub.publish(diagnostic_array(
            "plant", Level.WARN if slow else Level.OK, message, values,
            s_to_stamp(self.plant.time_s), hardware_id="pybullet"))

    def destroy_node(self) -> None:
        """Close the physics client, then the node."""
        self.plant.close()
        super().destroy_node()


def _joint_state_msg(state: PlantState) -> JointState:
    msg = JointState(name=list(state.joint_names),
                     position=state.joint_positions_rad.tolist(),
                     velocity=state.joint_velocities_rad_s.tolist(),
                     effort=state.joint_efforts_nm.tolist())
    msg.header.stamp = s_to_stamp(state.time_s)
    return msg


def _odometry_msg(state: PlantState) -> Odometry:
    msg = Odometry()
    msg.header.stamp = s_to_stamp(state.time_s)
    msg.header.frame_id = "odom"
    msg.child_frame_id = "base_link"
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = state.position_m.tolist()
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = state.orientation_xyzw.tolist()
    twist = msg.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = state.linear_velocity_body_m_s.tolist()
    twist.angular.x, twist.angular.y, twist.angular.z = (
        state.angular_velocity_body_rad_s.tolist())
    return msg


def main(args: list[str] | None = None) -> int:
    """Entry point of ``plant``."""
    return run_node(PlantNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
