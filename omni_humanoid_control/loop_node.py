"""What every control-loop node shares: parameters, timer, timing, freshness, diagnostics.

The position, velocity and acceleration loops and the PID baseline subclass
:class:`LoopNode` and implement :meth:`LoopNode.step`. This base class:

* declares the parameters common to all loops (robot config, kinematic model, limits,
  the three cascade rates, the stale-input timeout) with descriptions and ranges;
* refuses at start-up rates that break position < velocity < acceleration, or an
  acceleration loop slower than 200 Hz;
* runs the loop on a timer of the node's clock (sim time by default) and hands
  ``step`` the measured ``dt`` since the previous tick;
* tracks input freshness and publishes achieved rate, jitter, faults and the converged
  flag on /diagnostics once per second.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from omni_humanoid_control.core.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_control.core.limits import AxisLimits
from omni_humanoid_control.core.loop_health import InputFreshness, LoopRateMonitor
from omni_humanoid_control.core.robot_config import RobotConfig, load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.params import ParameterError, ParamSpec, declare_params
from omni_humanoid_ros.qos import profile_for

MIN_ACCELERATION_RATE_HZ = 200.0

COMMON_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("robot_config", "", "Path of robot.yaml; empty for the installed one."),
    ParamSpec("kinematics_mode", "physical",
              "Base model: 'physical' (derived from the roller geometry) or 'paper' "
              "(eqs 9-10 as printed)."),
    ParamSpec("position_rate_hz", 10.0, "Position loop (Prop. 5) timer rate.", 1.0, 100.0),
    ParamSpec("velocity_rate_hz", 50.0, "Velocity loop (Prop. 6) timer rate.", 2.0, 500.0),
    ParamSpec("acceleration_rate_hz", 250.0,
              "Acceleration loop (Prop. 7) timer rate; at least 200 Hz.", 1.0, 1000.0),
    ParamSpec("max_velocity", [0.4, 0.4, 1.0],
              "Per-axis velocity limits (x m/s, y m/s, yaw rad/s)."),
    ParamSpec("max_acceleration", [0.8, 0.8, 2.0],
              "Per-axis acceleration limits (x m/s^2, y m/s^2, yaw rad/s^2)."),
    ParamSpec("stale_timeout_s", 0.2,
              "An input older than this (sim time) is stale: outputs go to zero.", 0.01, 5.0),
)


def check_rate_order(values: dict[str, Any]) -> None:
    """Raise ParameterError unless position < velocity < acceleration >= 200 Hz."""
    p, v, a = (values[k] for k in ("position_rate_hz", "velocity_rate_hz",
                                   "acceleration_rate_hz"))
    if not p < v < a:
        raise ParameterError(
            f"loop rates must satisfy position < velocity < acceleration; got "
            f"position_rate_hz={p}, velocity_rate_hz={v}, acceleration_rate_hz={a}")
    if a < MIN_ACCELERATION_RATE_HZ:
        raise ParameterError(
            f"acceleration_rate_hz={a} is below the minimum {MIN_ACCELERATION_RATE_HZ} Hz")


def limits_from(values: dict[str, Any]) -> AxisLimits:
    """AxisLimits from the declared parameters; ParameterError if they are malformed."""
    try:
        return AxisLimits(
            max_velocity=tuple(float(v) for v in values["max_velocity"]),  # type: ignore[arg-type]
            max_acceleration=tuple(  # type: ignore[arg-type]
                float(a) for a in values["max_acceleration"]),
        )
    except ValueError as exc:
        raise ParameterError(str(exc)) from exc


class LoopNode(Node):
    """A periodic control loop; subclasses implement :meth:`step`.

    Args:
        name: node name (also the /diagnostics status name).
        rate_param: which of the three cascade rate parameters times this node (the PID
            baseline passes its own parameter name).
        own_params: the node's own ParamSpecs.
        inputs: names of the inputs whose freshness is tracked.
        producer_rate_params: for inputs made by another loop, the rate parameter of
            that loop; such an input is stale after three of its periods if that is
            longer than ``stale_timeout_s``.
    """

    def __init__(
        self,
        name: str,
        rate_param: str,
        own_params: Sequence[ParamSpec],
        inputs: Sequence[str],
        *,
        producer_rate_params: dict[str, str] | None = None,
        check_cascade_rates: bool = True,
    ) -> None:
        super().__init__(name)
        self.params = declare_params(self, (*COMMON_PARAMS, *own_params))
        if check_cascade_rates:
            check_rate_order(self.params)
        self.robot: RobotConfig = load_robot_config(self.params["robot_config"] or None)
        mode_name = self.params["kinematics_mode"]
        try:
            mode = KinematicsMode(mode_name)
        except ValueError as exc:
            raise ParameterError(
                f"kinematics_mode must be 'physical' or 'paper', got {mode_name!r}") from exc
        self.kinematics = BaseKinematics.from_geometry(self.robot.base, mode)
        self.limits = limits_from(self.params)
        self.rate_hz = float(self.params[rate_param])
        periods = {name: 1.0 / float(self.params[param])
                   for name, param in (producer_rate_params or {}).items()}
        self.freshness = InputFreshness(inputs, self.params["stale_timeout_s"], periods)
        self.monitor = LoopRateMonitor(self.rate_hz)
        self.fault = ""
        self.converged = False
        self._last_tick_s: float | None = None
        self._diag_pub = self.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS.name, profile_for(topics.DIAGNOSTICS.qos))
        self.create_timer(1.0 / self.rate_hz, self._on_timer)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"{name} at {self.rate_hz:g} Hz, {mode.value} kinematics, "
            f"limits v={self.limits.max_velocity} a={self.limits.max_acceleration}")

    def now_s(self) -> float:
        """The node clock (sim time by default) in seconds."""
        return self.get_clock().now().nanoseconds * 1e-9

    def mark_input(self, name: str) -> None:
        """Record that input ``name`` arrived now."""
        self.freshness.mark(name, self.now_s())

    def _on_timer(self) -> None:
        now = self.now_s()
        last, self._last_tick_s = self._last_tick_s, now
        if last is None or now <= last:
            return
        self.monitor.tick(now)
        stale = self.freshness.stale(now)
        if stale:
            fault = f"stale inputs: {', '.join(stale)}"
            if fault != self.fault:
                self.get_logger().warning(f"{fault}; outputs set to zero")
            self.fault = fault
            self.on_stale(now)
            return
        if self.fault:
            self.get_logger().info("inputs fresh again; resuming")
            self.fault = ""
        self.step(now, now - last)

    def step(self, now_s: float, dt_s: float) -> None:
        """One loop update at sim time ``now_s``, ``dt_s`` after the previous one."""
        raise NotImplementedError

    def on_stale(self, now_s: float) -> None:
        """Called instead of :meth:`step` while an input is stale: publish safe outputs."""
        raise NotImplementedError

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(
            name=self.get_name(),
            hardware_id="omni_humanoid",
            level=DiagnosticStatus.ERROR if self.fault else DiagnosticStatus.OK,
            message=self.fault or ("converged" if self.converged else "running"),
        )
        rate = self.monitor.achieved_rate_hz()
        jitter = self.monitor.jitter_p99_ms()
        status.values = [
            KeyValue(key="configured_rate_hz", value=f"{self.rate_hz:g}"),
            KeyValue(key="achieved_rate_hz", value="nan" if math.isnan(rate) else f"{rate:.3f}"),
            KeyValue(key="jitter_p99_ms", value="nan" if math.isnan(jitter) else f"{jitter:.3f}"),
            KeyValue(key="converged", value=str(self.converged).lower()),
            KeyValue(key="fault", value=self.fault),
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)
