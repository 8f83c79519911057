"""The velocity-command topics (docs/design.md#goals) of position_loop.

* ``/cmd_vel`` (Twist) and ``/cmd_vel_stamped`` (TwistStamped, frame ``base_link`` or
  empty) give the base velocity in ``base_link``; a command is validated
  (``core.velocity_command.validate_twist``), then held by the node's
  :class:`VelocityCommandFollower` for ``cmd_vel_timeout_s``.
* A rejected command (NaN/inf, wrong frame, beyond the limits by more than
  ``cmd_vel_margin``) is logged with its reason and counted on /diagnostics as
  ``<topic> <reason>``; nothing changes.

:class:`CmdVelOverride` is what position_loop and pid_baseline share: the first accepted
command cancels the goal queue and takes over; goals are rejected while it drives; once
the stream has timed out and the ramp is at rest, the robot keeps station there at its
yaw then, and goals are accepted again (docs/design.md#goals, "Pre-emption").

The rules are the core's; this module wires them to the topics.
"""

from __future__ import annotations

from collections.abc import Callable

from geometry_msgs.msg import Twist, TwistStamped

from omni_humanoid_control.config import GoalConfig, LoopConfig
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.goal_driver import GoalDriver
from omni_humanoid_core.limits import AxisLimits
from omni_humanoid_core.ticks import Tick
from omni_humanoid_core.velocity_command import (
    VelocityCommandFollower,
    VelocityCommandRejectedError,
    validate_twist,
)
from omni_humanoid_ros import topics
from omni_humanoid_ros.diagnostics import DiagnosticsReporter
from omni_humanoid_ros.runtime import LeanNode


class CmdVelInterface:
    """/cmd_vel and /cmd_vel_stamped of one node.

    Args:
        node: the node that subscribes.
        limits: the per-axis limits the commands are checked against.
        margin: the share beyond a limit that is clamped rather than rejected.
        diagnostics: where rejections are counted.
        on_command: called with each accepted body velocity (3,).
    """

    def __init__(self, node: LeanNode, limits: AxisLimits, margin: float,
                 diagnostics: DiagnosticsReporter,
                 on_command: Callable[[FloatArray], None]) -> None:
        self._node = node
        self._limits = limits
        self._margin = margin
        self._diagnostics = diagnostics
        self._on_command = on_command
        node.subscribe(topics.CMD_VEL, self._on_twist)
        node.subscribe(topics.CMD_VEL_STAMPED, self._on_stamped)

    def _on_twist(self, msg: Twist) -> None:
        self._accept(topics.CMD_VEL.name, msg, "")

    def _on_stamped(self, msg: TwistStamped) -> None:
        self._accept(topics.CMD_VEL_STAMPED.name, msg.twist, msg.header.frame_id)

    def _accept(self, topic: str, twist: Twist, frame_id: str) -> None:
        linear, angular = twist.linear, twist.angular
        try:
            velocity = validate_twist((linear.x, linear.y, linear.z),
                                      (angular.x, angular.y, angular.z), frame_id,
                                      self._limits, self._margin)
        except VelocityCommandRejectedError as exc:
            self._diagnostics.count(topic, exc.reason)
            self._node.get_logger().error(f"{topic} rejected: {exc}",
                                          throttle_duration_sec=1.0)
            return
        self._on_command(velocity)


class CmdVelOverride:
    """Velocity commands over a node's goals (module docstring).

    Args:
        node: the loop node (its clock times the commands, its diagnostics count them).
        driver: the node's goal driver, cancelled and handed back.
        config: the node's loop config (the limits and jerk the ramp keeps to).
        goal_config: the node's goal config (``cmd_vel_timeout_s``, ``cmd_vel_margin``).
        diagnostics: where rejections are counted.
        current_velocity: the base's estimated velocity in ``base_link`` (3,), or None
            before any odometry: a stream that takes over ramps from it.
    """

    def __init__(self, node: LeanNode, driver: GoalDriver, config: LoopConfig,
                 goal_config: GoalConfig, diagnostics: DiagnosticsReporter,
                 current_velocity: Callable[[], FloatArray | None]) -> None:
        self._node = node
        self._current_velocity = current_velocity
        self._driver = driver
        self.follower = VelocityCommandFollower(config.limits, config.jerk,
                                                goal_config.cmd_vel_timeout_s)
        self._last_tick_s = 0.0
        self.interface = CmdVelInterface(node, config.limits, goal_config.cmd_vel_margin,
                                         diagnostics, self._command)

    @property
    def busy(self) -> bool:
        """True while velocity commands drive the base (goals are rejected)."""
        return self.follower.engaged

    def _command(self, velocity: FloatArray) -> None:
        if not self.follower.engaged:
            self._driver.cancel()
            self._node.get_logger().info("velocity command takes over: goals cancelled")
        clock_s = self._node.get_clock().now().nanoseconds / 1e9
        self.follower.command(max(clock_s, self._last_tick_s), velocity,
                              None if self.follower.engaged else self._current_velocity())

    def step(self, tick: Tick, yaw: float) -> FloatArray | None:
        """The body velocity reference (3,) at ``tick`` while the commands drive, else
        None; at the tick the ramp comes to rest, the goals get the base back at ``yaw``."""
        self._last_tick_s = tick.t_s
        if not self.follower.engaged:
            return None
        out = self.follower.step(tick.t_s, tick.dt_s)
        if out.finished:
            self._driver.hand_back(yaw)
            self._node.get_logger().info("velocity commands timed out and at rest: goals "
                                         "accepted again")
        return out.velocity

    def release(self, yaw: float | None) -> None:
        """A stale input: drop the command (the node publishes its safe outputs) and, at
        a known ``yaw`` (rad), give the base back to the goals."""
        if self.follower.engaged:
            self.follower.release()
            if yaw is not None:
                self._driver.hand_back(yaw)
