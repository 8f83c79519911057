"""What every control-loop node shares: parameters, ticks from stamps, freshness, diagnostics.

The position, velocity and acceleration loops and the PID baseline subclass
:class:`LoopNode` and implement :meth:`LoopNode.step` and :meth:`LoopNode.on_stale`.
This base class:

* declares the parameters common to all loops (:class:`LoopConfig`: robot config,
  kinematic model, limits, the three cascade rates, the stale-input timeout, lockstep);
* refuses at start-up rates that break position < velocity < acceleration, or an
  acceleration loop slower than 200 Hz;
* ticks on the loop's own grid of sim time, ``k / rate``, with the inputs each tick
  should use chosen by their stamps (``core.ticks.TickScheduler``): there is no timer,
  the loop wakes for its trigger (the acceleration loop for /observer/odom, the slower
  loops for /clock) and, while a tick waits, for the inputs it waits for;
* stamps every output with its tick's time;
* calls :meth:`on_stale` instead of :meth:`step` when an input is older than its
  timeout, and publishes achieved rate, jitter, missed ticks, the inputs waited for,
  faults and the converged flag on /diagnostics once per second of wall time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from builtin_interfaces.msg import Time
from rclpy.subscription import Subscription

from omni_humanoid_control.core.kinematics import BaseKinematics, KinematicsMode
from omni_humanoid_control.core.limits import AxisLimits
from omni_humanoid_control.core.loop_health import InputFreshness, LoopRateMonitor
from omni_humanoid_control.core.robot_config import RobotConfig, load_robot_config
from omni_humanoid_control.core.ticks import NS_PER_S, Tick, TickScheduler
from omni_humanoid_ros import topics
from omni_humanoid_ros.conversions import ns_to_stamp
from omni_humanoid_ros.diagnostics import Level, diagnostic_array, number
from omni_humanoid_ros.params import LockstepParam, ParameterError, RobotConfigParam, param
from omni_humanoid_ros.runtime import LeanNode

MIN_ACCELERATION_RATE_HZ = 200.0


@dataclass(frozen=True, kw_only=True)
class LoopConfig(LockstepParam, RobotConfigParam):
    """The parameters every loop and the PID baseline share (config/cascade.yaml ``/**``)."""

    kinematics_mode: str = param(
        "physical", "Base model: 'physical' (derived from the roller geometry) or 'paper' "
        "(eqs 9-10 as printed).")
    position_rate_hz: float = param(10.0, "Position loop (Prop. 5) rate in sim time.",
                                    1.0, 100.0)
    velocity_rate_hz: float = param(50.0, "Velocity loop (Prop. 6) rate in sim time.",
                                    2.0, 500.0)
    acceleration_rate_hz: float = param(
        250.0, "Acceleration loop (Prop. 7) rate in sim time; at least 200 Hz.", 1.0, 1000.0)
    max_velocity: tuple[float, ...] = param(
        (0.4, 0.4, 1.0), "Per-axis velocity limits (x m/s, y m/s, yaw rad/s).")
    max_acceleration: tuple[float, ...] = param(
        (0.8, 0.8, 2.0), "Per-axis acceleration limits (x m/s^2, y m/s^2, yaw rad/s^2).")
    stale_timeout_s: float = param(
        0.2, "An input older than this (sim time) is stale: outputs go to zero.", 0.01, 5.0)
    observer_rate_hz: float = param(
        250.0, "Rate of /observer/odom and /observer/accel in sim time: the sensors' rate "
        "(config/sensors.yaml).", 1.0, 10000.0)
    input_grace_s: float = param(
        0.005, "Free-running: the longest wall time a due tick waits for its inputs before "
        "it runs with the newest ones there are (lockstep waits without a limit).",
        0.0, 1.0)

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
        """This node's own rate (each loop's config names its rate)."""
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

class LoopNode(LeanNode, Generic[C]):
    """A control loop on the ticks of its inputs; subclasses implement the step.

    Args:
        name: node name (also the /diagnostics status name).
        config_type: the node's config class; its parameters are declared here.
        producer_rate_params: per input name, the config field of its producer's rate.
        trigger: the input whose messages wake the loop; None wakes it on /clock (the
            slower loops: one wake per clock tick instead of per 250 Hz message).
        check_cascade_rates: refuse rates that break the cascade's order.
    """

    def __init__(self, name: str, config_type: type[C], producer_rate_params: dict[str, str],
                 *, trigger: str | None = None, check_cascade_rates: bool = True) -> None:
        super().__init__(name)
        self.config: C = config_type.declare(self)
        config = self.config
        self.lockstep = config.lockstep
        if check_cascade_rates:
            config.check_rate_order()
        self.robot: RobotConfig = load_robot_config(config.robot_config or None)
        self.kinematics = BaseKinematics.from_geometry(self.robot.base, config.mode)
        self.limits = config.limits
        self.rate_hz = config.loop_rate_hz
        producers = {n: float(getattr(config, f)) for n, f in producer_rate_params.items()}
        self.scheduler = TickScheduler(self.rate_hz, producers, lockstep=config.lockstep,
                                       grace_s=config.input_grace_s)
        self.freshness = InputFreshness(
            producers, config.stale_timeout_s,
            {n: 1.0 / rate for n, rate in producers.items() if rate < self.rate_hz})
        self.monitor = LoopRateMonitor(self.rate_hz)
        self._inputs: dict[str, Subscription] = {}
        self._trigger = trigger
        self.fault = ""
        self.converged = False
        self._last_input_wall = time.monotonic()
        self._diag_pub = self.publisher(topics.DIAGNOSTICS)
        self.every(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"{name} at {self.rate_hz:g} Hz, {config.mode.value} kinematics, "
            f"limits v={self.limits.max_velocity} a={self.limits.max_acceleration}"
            + (", lockstep" if config.lockstep else ""))

    # -- inputs -----------------------------------------------------------------------
    def input(self, name: str, topic: topics.Topic,
              decode: Callable[[bytes], tuple[int, Any] | None]) -> Subscription:
        """Subscribe input ``name`` (raw CDR): ``decode(data)`` gives (stamp ns, value), or
        None to drop the message."""

        def callback(data: bytes) -> None:
            try:
                decoded = decode(data)
            except ValueError as exc:
                self.get_logger().warning(f"{topic.name} ignored: {exc}",
                                          throttle_duration_sec=1.0)
                return
            if decoded is None:
                return
            self._last_input_wall = time.monotonic()
            self.scheduler.offer(name, decoded[0], decoded[1])

        sub = self.subscribe(topic, callback, polled=name != self._trigger, raw=True)
        self._inputs[name] = sub
        return sub

    def waiting_on(self) -> Iterable[Subscription]:
        """The trigger, and the inputs a due tick still waits for (all before the first)."""
        if self.scheduler.time_ns is None:
            return list(self._inputs.values())
        waited = [self._inputs[n] for n in self.scheduler.waiting_for()]
        if self._trigger is not None:
            waited.append(self._inputs[self._trigger])
        else:
            clock = self.clock_subscription()
            waited.extend([clock] if clock is not None else self._inputs.values())
        return waited

    def wake_at_s(self) -> float | None:
        return self.scheduler.wall_deadline()

    # -- ticks ------------------------------------------------------------------------
    def ready(self) -> bool:
        """The node's own condition for a tick in lockstep (the goal loops: a goal)."""
        return True

    def on_wake(self, now_s: float) -> None:
        if self.clock_subscription() is not None:  # sim time: the clock moves the ticks too
            clock_ns = self.get_clock().now().nanoseconds
            if clock_ns > 0:
                self.scheduler.offer_time(clock_ns)
        for tick in self.scheduler.due(now_s, ready=self.ready()):
            self._run(tick)

    def _run(self, tick: Tick) -> None:
        self.monitor.tick(tick.t_s)
        for name, value in tick.inputs.items():
            if value is not None:
                self.freshness.mark(name, value[0] / NS_PER_S)
        stale = self.freshness.stale(tick.t_s)
        if stale:
            fault = f"stale inputs: {', '.join(stale)}"
            if fault != self.fault:
                self.get_logger().warning(f"{fault}; outputs set to zero")
            self.fault = fault
            self.on_stale(tick)
            return
        if self.fault:
            self.get_logger().info("inputs fresh again; resuming")
            self.fault = ""
        self.step(tick)

    def step(self, tick: Tick) -> None:
        """One loop update for ``tick`` (its inputs are fresh)."""
        raise NotImplementedError

    def on_stale(self, tick: Tick) -> None:
        """Called instead of :meth:`step` while an input is stale: publish safe outputs."""
        raise NotImplementedError

    @staticmethod
    def value(tick: Tick, name: str) -> Any:
        """The value of input ``name`` at ``tick`` (fresh in :meth:`step`)."""
        entry = tick.inputs[name]
        assert entry is not None
        return entry[1]

    @staticmethod
    def stamp(tick: Tick) -> Time:
        """The header stamp of the tick's outputs."""
        return ns_to_stamp(tick.t_ns)

    def _publish_diagnostics(self) -> None:
        silent_s = time.monotonic() - self._last_input_wall
        waiting = self.scheduler.waiting_for()
        values = {
            "configured_rate_hz": f"{self.rate_hz:g}",
            "achieved_rate_hz": number(self.monitor.achieved_rate_hz()),
            "jitter_p99_ms": number(self.monitor.jitter_p99_ms()),
            "missed_ticks": str(self.scheduler.missed),
            "waiting_for": ",".join(waiting),
            "inputs_silent_s": f"{silent_s:.1f}",
            "converged": str(self.converged).lower(),
            "fault": self.fault,
        }
        fault = self.fault or (f"no input for {silent_s:.1f} s (wall)" if silent_s > 1.0
                               else "")
        level = Level.ERROR if fault else Level.OK
        message = fault or ("converged" if self.converged else "running")
        self._diag_pub.publish(diagnostic_array(self.get_name(), level, message, values,
                                                self.get_clock().now().to_msg()))
