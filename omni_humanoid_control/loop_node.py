# Over 200 lines: the subscriptions and input waits all four loops share; their rules are core.
"""What every control-loop node shares: parameters, ticks from stamps, freshness, diagnostics.

The position, velocity and acceleration loops and the PID baseline subclass
:class:`LoopNode` and implement :meth:`LoopNode.step` and :meth:`LoopNode.on_stale`.
This base class:

* declares the parameters common to all loops (``config.LoopConfig``: robot config,
  kinematic model, limits, the three cascade rates, the stale-input timeout, lockstep);
* refuses at start-up rates that break position < velocity < acceleration, or an
  acceleration loop slower than 200 Hz;
* ticks on the loop's own grid of sim time, ``k / rate``, with the inputs each tick
  should use chosen by their stamps (``core.ticks.TickScheduler``): there is no timer,
  the loop wakes for its trigger (the acceleration loop for /observer/odom, the slower
  loops for /clock) and, while a tick waits, for the inputs it waits for;
* stamps every output with its tick's time;
* calls :meth:`on_stale` instead of :meth:`step` when an input is older than its
  timeout, and publishes achieved rate (published ticks over sim time), jitter, missed
  ticks, the inputs waited for, the mode (``stale`` with the stale inputs, or
  ``running``), faults and the converged flag on /diagnostics once per second of wall
  time; WARN when fewer ticks were published than the rate gives
  (``core.loop_health.LoopRateMonitor.shortfall``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Generic, TypeVar

from builtin_interfaces.msg import Time
from rclpy.subscription import Subscription

from omni_humanoid_control.config import LoopConfig
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.kinematics import BaseKinematics, rotate_world_to_body
from omni_humanoid_core.loop_health import InputFreshness, LoopRateMonitor
from omni_humanoid_core.robot_config import RobotConfig, load_robot_config
from omni_humanoid_core.stream_gate import PublisherGate
from omni_humanoid_core.ticks import Deferred, Tick, TickScheduler
from omni_humanoid_ros import cdr, topics
from omni_humanoid_ros.conversions import ns_to_stamp
from omni_humanoid_ros.diagnostics import DiagnosticsReporter, Report, Silence, number
from omni_humanoid_ros.params import declare_config
from omni_humanoid_ros.runtime import LeanNode

C = TypeVar("C", bound=LoopConfig)
#: The silence watched on /diagnostics: of every input at once ("no input for 2.0 s").
ANY_INPUT = "input"


class LoopNode(LeanNode, Generic[C]):
    """A control loop on the ticks of its inputs; subclasses implement the step.

    Args:
        name: node name (also the /diagnostics status name).
        config_type: the node's config class; its parameters are declared here.
        producer_rate_params: per input name, the config field of its producer's rate (or
            a function of the config giving them, for inputs that depend on it).
        trigger: the input whose messages wake the loop; None wakes it on /clock (the
            slower loops: one wake per clock tick instead of per 250 Hz message).
        check_cascade_rates: refuse rates that break the cascade's order.
    """

    def __init__(self, name: str, config_type: type[C],
                 producer_rate_params: dict[str, str] | Callable[[C], dict[str, str]],
                 *, trigger: str | None = None, check_cascade_rates: bool = True) -> None:
        super().__init__(name)
        self.config: C = declare_config(config_type, self)
        config = self.config
        if callable(producer_rate_params):
            producer_rate_params = producer_rate_params(config)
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
        #: Each input's publisher rule (core.stream_gate), by topic.
        self.publisher_gates: dict[str, PublisherGate] = {}
        self._trigger = trigger
        self.fault = ""
        #: The inputs stale at the last tick, and how many ticks ran stale.
        self.stale_inputs: list[str] = []
        self.stale_ticks = 0
        self.converged = False
        self.diagnostics = DiagnosticsReporter(self, self._report,
                                               inputs=[Silence(ANY_INPUT, "inputs_silent_s")])
        self.get_logger().info(
            f"{name} at {self.rate_hz:g} Hz, {config.mode.value} kinematics, "
            f"limits v={self.limits.max_velocity} a={self.limits.max_acceleration}"
            + (", lockstep" if config.lockstep else ""))

    # -- inputs -----------------------------------------------------------------------
    def input(self, name: str, topic: topics.Topic,
              decode: Callable[[bytes], tuple[int, Any] | None]) -> Subscription:
        """Subscribe input ``name`` (raw CDR): ``decode(data)`` gives (stamp ns, value), or
        None to drop the message.

        An input published faster than the loop ticks is decoded only for the messages its
        ticks use: the rest are ordered by their header stamp (``cdr.header_stamp_ns``),
        so such an input must be a stamped message whose ``decode`` returns that stamp. A
        malformed message no tick uses is not counted; one whose stamp cannot be read is,
        when it arrives."""

        def checked(data: bytes) -> tuple[int, Any] | None:
            try:
                decoded = decode(data)
            except ValueError as exc:
                self.diagnostics.count(topic.name, "malformed")
                self.get_logger().warning(f"{topic.name} ignored: {exc}",
                                          throttle_duration_sec=1.0)
                return None
            if decoded is None:
                self.diagnostics.count(topic.name, "non_finite")
            return decoded

        gate = PublisherGate(handover=self.config.publisher_handover_messages)
        self.publisher_gates[topic.name] = gate

        def foreign(info: dict[str, Any]) -> bool:
            if gate.admit(info.get("publication_sequence_number")):
                return False
            self.diagnostics.count(topic.name, "foreign_publisher")
            return True

        def callback(data: bytes, info: dict[str, Any]) -> None:
            if foreign(info):
                return
            decoded = checked(data)
            if decoded is not None:
                self._offer(topic, name, decoded[0], decoded[1])

        def deferred(data: bytes, info: dict[str, Any]) -> None:
            if foreign(info):
                return
            try:
                stamp_ns = cdr.header_stamp_ns(data)
            except ValueError:
                checked(data)  # counts and logs it
                return
            self._offer(topic, name, stamp_ns, Deferred(data))

        def value_of(data: bytes) -> Any:
            decoded = checked(data)
            return None if decoded is None else decoded[1]

        lazy = self.scheduler.inputs[name].producer_period_ns < self.scheduler.period_ns
        if lazy:
            self.scheduler.defer(name, value_of)
        sub = self.subscribe(topic, deferred if lazy else callback,
                             polled=name != self._trigger, raw=True)
        self._inputs[name] = sub
        return sub

    def _offer(self, topic: topics.Topic, name: str, stamp_ns: int, value: Any) -> None:
        self.diagnostics.received(ANY_INPUT)
        if not self.scheduler.offer(name, stamp_ns, value):
            self.diagnostics.count(topic.name, "out_of_order")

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
        published = self.published_by_topic.total()
        stale = self.freshness.stale_at(tick)
        fault = f"stale inputs: {', '.join(stale)}" if stale else ""
        if fault and fault != self.fault:
            self.get_logger().warning(f"{fault}; outputs set to zero")
        elif self.fault and not fault:
            self.get_logger().info("inputs fresh again; resuming")
        self.fault = fault
        self.stale_inputs = stale
        if stale:
            self.on_stale(tick)
            self.stale_ticks += 1
        else:
            self.step(tick)
        if self.published_by_topic.total() > published:  # the achieved rate counts published ticks
            self.monitor.tick(tick.t_s)

    def step(self, tick: Tick) -> None:
        """One loop update for ``tick`` (its inputs are fresh)."""
        raise NotImplementedError

    def on_stale(self, tick: Tick) -> None:
        """Called instead of :meth:`step` while an input is stale: publish safe outputs."""
        raise NotImplementedError

    @staticmethod
    def stamp(tick: Tick) -> Time:
        """The header stamp of the tick's outputs."""
        return ns_to_stamp(tick.t_ns)

    def _report(self) -> Report:
        """The loop's part of its /diagnostics (the stale inputs are its fault)."""
        publishers = {name: self.count_publishers(name) for name in self.publisher_gates}
        shared = [f"{n} publishers on {name}" for name, n in publishers.items() if n > 1]
        warnings = [w for w in (self.monitor.shortfall(),) if w]
        if shared:
            warnings.append("; ".join(shared) + " (only the first one's messages are used)")
        return Report(values={
            **{f"{name} publishers": str(n) for name, n in publishers.items()},
            "configured_rate_hz": f"{self.rate_hz:g}",
            "achieved_rate_hz": number(self.monitor.achieved_rate_hz()),
            "mode": "stale" if self.stale_inputs else "running",
            "stale_inputs": ",".join(self.stale_inputs),
            "stale_ticks": str(self.stale_ticks),
            "jitter_p99_ms": number(self.monitor.jitter_p99_ms()),
            "missed_ticks": str(self.scheduler.missed),
            "schedule_restarts": str(self.scheduler.restarts),
            "clock_jumps_ignored": str(self.scheduler.ignored_times),
            "waiting_for": ",".join(self.scheduler.waiting_for()),
            "converged": str(self.converged).lower(),
            "fault": self.fault,
        }, fault=self.fault, message="converged" if self.converged else "running",
            warning="; ".join(warnings))

    def body_velocity(self) -> FloatArray | None:
        """The newest estimated velocity in ``base_link``, if odometry came (an ``odom``
        input of the loop's scheduler)."""
        newest = self.scheduler.inputs["odom"].newest
        if newest is None:
            return None
        pose, velocity = newest[1]
        return rotate_world_to_body(velocity, float(pose[2]))
