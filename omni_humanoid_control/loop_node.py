"""What every control-loop node shares: parameters, timer, timing, freshness, diagnostics.

The position, velocity and acceleration loops and the PID baseline subclass
:class:`LoopNode` and implement :meth:`LoopNode.step`. This base class:

* declares the parameters common to all loops (:class:`LoopConfig`: robot config,
  kinematic model, limits, the three cascade rates, the stale-input timeout);
* refuses at start-up rates that break position < velocity < acceleration, or an
  acceleration loop slower than 200 Hz;
* runs the loop on a timer of the node's clock (sim time by default) and hands
  ``step`` the measured ``dt`` since the previous tick;
* tracks input freshness and publishes achieved rate, jitter, faults and the converged
  flag on /diagnostics once per second.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from omni_humanoid_control.core.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_control.core.limits import AxisLimits
from omni_humanoid_control.core.loop_health import InputFreshness, LoopRateMonitor
from omni_humanoid_control.core.robot_config import RobotConfig, load_robot_config
from omni_humanoid_ros import topics
from omni_humanoid_ros.diagnostics import Level, diagnostic_array, number
from omni_humanoid_ros.params import ParameterError, RobotConfigParam, param
from omni_humanoid_ros.qos import profile_for

MIN_ACCELERATION_RATE_HZ = 200.0


@dataclass(frozen=True, kw_only=True)
class LoopConfig(RobotConfigParam):
    """The parameters every loop and the PID baseline share (config/cascade.yaml ``/**``)."""

    kinematics_mode: str = param(
        "physical", "Base model: 'physical' (derived from the roller geometry) or 'paper' "
        "(eqs 9-10 as printed).")
    position_rate_hz: float = param(10.0, "Position loop (Prop. 5) timer rate.", 1.0, 100.0)
    velocity_rate_hz: float = param(50.0, "Velocity loop (Prop. 6) timer rate.", 2.0, 500.0)
    acceleration_rate_hz: float = param(
        250.0, "Acceleration loop (Prop. 7) timer rate; at least 200 Hz.", 1.0, 1000.0)
    max_velocity: tuple[float, ...] = param(
        (0.4, 0.4, 1.0), "Per-axis velocity limits (x m/s, y m/s, yaw rad/s).")
    max_acceleration: tuple[float, ...] = param(
        (0.8, 0.8, 2.0), "Per-axis acceleration limits (x m/s^2, y m/s^2, yaw rad/s^2).")
    stale_timeout_s: float = param(
        0.2, "An input older than this (sim time) is stale: outputs go to zero.", 0.01, 5.0)

    def __post_init__(self) -> None:
        try:
            KinematicsMode(self.kinematics_mode)
        except ValueError:
            raise ParameterError("kinematics_mode must be 'physical' or 'paper', got "
                                 f"{self.kinematics_mode!r}") from None
        _ = self.limits  # validates the limits at start-up

    @property
    def mode(self) -> KinematicsMode:
        """The base model."""
        return KinematicsMode(self.kinematics_mode)

    @property
    def limits(self) -> AxisLimits:
        """The per-axis limits; ParameterError if they are malformed."""
        try:
            return AxisLimits(
                max_velocity=_triple(self.max_velocity),
                max_acceleration=_triple(self.max_acceleration))
        except ValueError as exc:
            raise ParameterError(str(exc)) from exc

    @property
    def loop_rate_hz(self) -> float:
        """This node's own timer rate (each loop's config names its rate)."""
        raise NotImplementedError

    def check_rate_order(self) -> None:
        """Raise ParameterError unless position < velocity < acceleration >= 200 Hz."""
        p, v, a = self.position_rate_hz, self.velocity_rate_hz, self.acceleration_rate_hz
        if not p < v < a:
            raise ParameterError(
                f"loop rates must satisfy position < velocity < acceleration; got "
                f"position_rate_hz={p}, velocity_rate_hz={v}, acceleration_rate_hz={a}")
        if a < MIN_ACCELERATION_RATE_HZ:
            raise ParameterError(
                f"acceleration_rate_hz={a} is below the minimum {MIN_ACCELERATION_RATE_HZ} Hz")


def _triple(values: Sequence[float]) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f"expected three per-axis values (x, y, yaw), got {list(values)}")
    return (float(values[0]), float(values[1]), float(values[2]))


C = TypeVar("C", bound=LoopConfig)


class LoopNode(Node, Generic[C]):
    """A periodic control loop; subclasses implement :meth:`step` and :meth:`on_stale`.

    Args:
        name: node name (also the /diagnostics status name).
        config_type: the node's config class; its parameters are declared here.
        inputs: names of the inputs whose freshness is tracked.
        producer_rate_params: for inputs made by another loop, the config field of that
            loop's rate; such an input is stale after three of its periods if that is
            longer than ``stale_timeout_s``.
        check_cascade_rates: refuse rates that break the cascade's order.
    """

    def __init__(
        self,
        name: str,
        config_type: type[C],
        inputs: Sequence[str],
        *,
        producer_rate_params: dict[str, str] | None = None,
        check_cascade_rates: bool = True,
    ) -> None:
        super().__init__(name)
        self.config: C = config_type.declare(self)
        config = self.config
        if check_cascade_rates:
            config.check_rate_order()
        self.robot: RobotConfig = load_robot_config(config.robot_config or None)
        self.kinematics = BaseKinematics.from_geometry(self.robot.base, config.mode)
        self.limits = config.limits
        self.rate_hz = config.loop_rate_hz
        periods = {n: 1.0 / float(getattr(config, field))
                   for n, field in (producer_rate_params or {}).items()}
        self.freshness = InputFreshness(inputs, config.stale_timeout_s, periods)
        self.monitor = LoopRateMonitor(self.rate_hz)
        self.fault = ""
        self.converged = False
        self._last_tick_s: float | None = None
        self._diag_pub = self.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS.name, profile_for(topics.DIAGNOSTICS.qos))
        self.create_timer(1.0 / self.rate_hz, self._on_timer)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"{name} at {self.rate_hz:g} Hz, {config.mode.value} kinematics, "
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
        values = {
            "configured_rate_hz": f"{self.rate_hz:g}",
            "achieved_rate_hz": number(self.monitor.achieved_rate_hz()),
            "jitter_p99_ms": number(self.monitor.jitter_p99_ms()),
            "converged": str(self.converged).lower(),
            "fault": self.fault,
        }
        level = Level.ERROR if self.fault else Level.OK
        message = self.fault or ("converged" if self.converged else "running")
        self._diag_pub.publish(diagnostic_array(self.get_name(), level, message, values,
                                                self.get_clock().now().to_msg()))
