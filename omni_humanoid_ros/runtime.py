"""The nodes' runtime: one wait set, woken only by what a node is waiting for (rclpy side).

rclpy 7.1.6 (the only Jazzy rclpy on PyPI) has no executor that fits a 2-core budget:
SingleThreadedExecutor costs about 480 us of CPU per message, the EventsExecutor fires
sim-time timers twice under load and cannot pass message info, and on this machine the
biggest cost is waking a thread at all (about 200 us with cold caches). So every node
runs on :class:`NodeRuntime`, a single-threaded loop over rcl's wait set that:

* wakes only for the subscriptions a node *waits on* now (:meth:`LeanNode.waiting_on`),
  and at the wall time it asks for (:meth:`LeanNode.wake_at_s`);
* at each wake takes every pending message of *every* subscription, waited on or not,
  and calls its callback, so one wake serves many messages;
* serves the node's services (the parameter services answer ``ros2 param``);
* never sleeps more than :data:`MAX_WAIT_S`, so a SIGINT/SIGTERM flag set by a Python
  signal handler is seen within that time.

There are no rclpy timers: periodic wall-clock work is a :meth:`LeanNode.every` callback,
and the control loops tick from the stamps of their inputs (``core.ticks``).
"""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Any, cast

from rclpy.clock import ROSClock
from rclpy.clock_type import ClockType
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from rclpy.time import Time
from rclpy.time_source import TimeSource

from omni_humanoid_ros import cdr
from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.topics import Topic, message_class

#: Longest single wait (s): the latency of a stop request set by a signal handler.
MAX_WAIT_S = 0.1
#: The start of the line a node logs when destroyed: its published messages per topic.
PUBLISHED_LOG = "published: "
#: Most messages taken from one subscription per wake (the rest wait for the next).
MAX_TAKE = 500

_WITH_INFO = Subscription.CallbackType.WithMessageInfo


@dataclass
class _WallTimer:
    period_s: float
    callback: Callable[[], None]
    next_s: float


class LeanNode(Node):
    """A Node for :class:`NodeRuntime`: it says what to wait on and when to wake.

    Subclasses create subscriptions as usual; by default every subscription wakes the
    node. :meth:`poll` marks one that is only taken at wakes caused by something else,
    and :meth:`waiting_on` may add polled ones while a tick waits for them.
    """

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        #: Set to end the process with this exit code (checked after every wake).
        self.exit_code: int | None = None
        self._polled: set[int] = set()
        self._wall_timers: list[_WallTimer] = []
        self._clock_cache: tuple[int, Subscription | None] | None = None
        #: Messages published per topic by the publishers of :meth:`publisher` and
        #: :meth:`counted`; logged when the node is destroyed (:data:`PUBLISHED_LOG`).
        self.published_by_topic: Counter[str] = Counter()

    # A class default: rclpy's time source subscribes /clock inside Node.__init__.
    _entity_version = 0

    @property
    def entity_version(self) -> int:
        """Counts the subscriptions created and destroyed (the runtime rebuilds on change)."""
        return self._entity_version

    def create_subscription(self, *args: Any, **kwargs: Any) -> Subscription:
        self._entity_version += 1
        return super().create_subscription(*args, **kwargs)

    def destroy_subscription(self, subscription: Subscription) -> bool:
        self._entity_version += 1
        return super().destroy_subscription(subscription)

    #: Lockstep streams (``qos.LOCKSTEP_QOS``); set from the node's config before it
    #: creates its publishers and subscriptions.
    lockstep = False

    def publisher(self, topic: Topic) -> Publisher:
        """A publisher on ``topic`` with its QoS kind's profile (:meth:`counted`)."""
        return self.counted(self.create_publisher(
            message_class(topic.type), topic.name,
            profile_for(topic.qos, lockstep=self.lockstep)))

    def counted(self, publisher: Publisher) -> Publisher:
        """``publisher``, its messages counted in :attr:`published_by_topic`; returns it."""
        publish, topic, counts = publisher.publish, publisher.topic_name, self.published_by_topic

        def counting(msg: Any) -> None:
            publish(msg)
            counts[topic] += 1

        publisher.publish = counting  # type: ignore[method-assign]
        return publisher

    def destroy_node(self) -> None:
        """Log what the node published (the run's loss check reads it), then destroy it."""
        counts = ", ".join(f"{t} {n}" for t, n in sorted(self.published_by_topic.items()))
        # stderr, not the logger: after SIGINT/SIGTERM the context and /rosout are gone.
        print(f"[{self.get_name()}] {PUBLISHED_LOG}{counts}", file=sys.stderr, flush=True)
        super().destroy_node()

    def subscribe(self, topic: Topic, callback: Callable[..., None], *, polled: bool = False,
                  raw: bool = False) -> Subscription:
        """A subscription to ``topic`` with its QoS kind's profile (``polled``: :meth:`poll`)."""
        qos = profile_for(topic.qos, lockstep=self.lockstep)
        sub = self.create_subscription(message_class(topic.type), topic.name, callback, qos,
                                       raw=raw)
        return self.poll(sub) if polled else sub

    def poll(self, subscription: Subscription) -> Subscription:
        """Take ``subscription``'s messages without waking for them; returns it."""
        self._polled.add(id(subscription))
        return subscription

    def drop_clock(self) -> None:
        """For a node that never reads the clock (it stamps outputs with its inputs'
        stamps): no /clock subscription, whatever ``use_sim_time`` says."""
        self.set_parameters([Parameter("use_sim_time", value=False)])

    def clock_subscription(self) -> Subscription | None:
        """The /clock subscription of rclpy's time source (use_sim_time), if any."""
        if self._clock_cache is None or self._clock_cache[0] != self._entity_version:
            clock = next((s for s in self.subscriptions
                          if getattr(s.callback, "__func__", None) is TimeSource.clock_callback),
                         None)
            self._clock_cache = (self._entity_version, clock)
        return self._clock_cache[1]

    def every(self, period_s: float, callback: Callable[[], None]) -> None:
        """Call ``callback`` every ``period_s`` of wall time (steady clock), from the loop."""
        self._wall_timers.append(_WallTimer(period_s, callback, time.monotonic() + period_s))

    def waiting_on(self) -> Iterable[Subscription]:
        """The subscriptions whose next message should wake the node.

        Default: every one not polled, except rclpy's /clock subscription (with
        use_sim_time the node clock still follows /clock: it is taken at every wake).
        """
        clock = self.clock_subscription()
        return [s for s in self.subscriptions if id(s) not in self._polled and s is not clock]

    def wake_at_s(self) -> float | None:
        """The steady-clock time (s) of the node's next own deadline, if any."""
        return None

    def on_wake(self, now_s: float) -> None:
        """Called after every wake, once the pending messages are taken."""

    def next_deadline_s(self) -> float | None:
        """The earliest of :meth:`wake_at_s` and the wall timers."""
        deadlines = [t.next_s for t in self._wall_timers]
        own = self.wake_at_s()
        if own is not None:
            deadlines.append(own)
        return min(deadlines) if deadlines else None

    def run_timers(self, now_s: float) -> None:
        """Run every wall timer that is due (once each; a late one is not repeated)."""
        for timer in self._wall_timers:
            if now_s >= timer.next_s:
                timer.next_s = max(timer.next_s + timer.period_s, now_s)
                timer.callback()


def _taker(sub: Subscription) -> Callable[[], None]:
    """A function that takes every pending message of ``sub`` and calls its callback."""
    take, msg_type, raw, callback = sub.handle.take_message, sub.msg_type, sub.raw, sub.callback
    with_info = sub._callback_type is _WITH_INFO

    def take_all() -> None:
        for _ in range(MAX_TAKE):
            taken = take(msg_type, raw)
            if taken is None:
                return
            if with_info:
                callback(taken[0], taken[1])
            else:
                callback(taken[0])

    return take_all


def _clock_taker(sub: Subscription, clock: ROSClock) -> Callable[[], None]:
    """A function that takes every pending /clock message of rclpy's time source as bytes
    and sets ``clock`` to the newest, as ``TimeSource.clock_callback`` would, without a
    message object per take: building them was about a fifth of a slow loop's CPU. A time
    before the epoch is skipped (rclpy's callback raises on it)."""
    take, msg_type = sub.handle.take_message, sub.msg_type

    def take_all() -> None:
        newest = None
        for _ in range(MAX_TAKE):
            taken = take(msg_type, True)
            if taken is None:
                break
            newest = taken[0]
        if newest is not None:
            stamp_ns = cdr.header_stamp_ns(newest)
            if stamp_ns >= 0:
                clock.set_ros_time_override(Time(nanoseconds=stamp_ns,
                                                 clock_type=ClockType.ROS_TIME))

    return take_all


class NodeRuntime:
    """The single-threaded loop of one or more :class:`LeanNode` (module docstring).

    Several nodes in one runtime (``omni-humanoid run --compose``) share one process and
    one DDS participant: a message between them is delivered within the process, and one
    wake serves all of them.
    """

    def __init__(self, *nodes: LeanNode) -> None:
        if not nodes or len({id(n.context) for n in nodes}) != 1:
            raise ValueError("a runtime runs one or more nodes of one context")
        self.nodes = nodes
        self._context = nodes[0].context
        self._wake = GuardCondition(None, None, context=self._context)
        self._stack: ExitStack | None = None
        self._entities: tuple[int, ...] | None = None
        self._takers: list[Callable[[], None]] = []
        self._subs: list[Subscription] = []
        self._services: list[Any] = []
        self._wait_set: Any = None

    def wake(self) -> None:
        """Wake the loop from another thread."""
        self._wake.trigger()

    def _rebuild(self) -> None:
        key = tuple(n.entity_version for n in self.nodes)
        if key == self._entities:
            return
        subs = [s for node in self.nodes for s in node.subscriptions]
        services = [s for node in self.nodes for s in node.services]
        if self._stack is not None:
            self._stack.close()
        self._stack = ExitStack()
        # Entering a handle keeps the entity alive while it is in the wait set.
        for sub in subs:
            self._stack.enter_context(sub.handle)
        for service in services:
            self._stack.enter_context(service.handle)
        self._stack.enter_context(self._wake.handle)
        self._stack.enter_context(cast("Any", self._context.handle))
        self._subs, self._services, self._entities = subs, services, key
        clocks = {id(c): node.get_clock() for node in self.nodes
                  if (c := node.clock_subscription()) is not None}
        self._takers = [_clock_taker(s, cast("ROSClock", clocks[id(s)])) if id(s) in clocks
                        else _taker(s) for s in subs]
        self._wait_set = _rclpy.WaitSet(len(subs), 1, 0, 0, len(services), 0,
                                        self._context.handle)

    def spin_once(self, timeout_s: float = MAX_WAIT_S) -> bool:
        """Wait for what the nodes wait on (at most ``timeout_s`` or their earliest
        deadline), take every pending message and request, then call each
        :meth:`LeanNode.on_wake`. Returns False once the context is shut down."""
        if not self._context.ok():
            return False
        self._rebuild()
        now = time.monotonic()
        deadlines = [d for d in (n.next_deadline_s() for n in self.nodes) if d is not None]
        wait_s = timeout_s if not deadlines else min(timeout_s, max(0.0, min(deadlines) - now))
        waited = {id(s) for node in self.nodes for s in node.waiting_on()}
        ws = self._wait_set
        ws.clear_entities()
        for sub in self._subs:
            if id(sub) in waited:
                ws.add_subscription(sub.handle)
        for service in self._services:
            ws.add_service(service.handle)
        ws.add_guard_condition(self._wake.handle)
        ws.wait(int(wait_s * 1e9))
        if not self._context.ok():
            return False
        for take in self._takers:
            take()
        for index, service in enumerate(self._services):
            if ws.is_ready("service", index):
                self._serve(service)
        now = time.monotonic()
        for node in self.nodes:
            node.run_timers(now)
            node.on_wake(now)
        return True

    @staticmethod
    def _serve(service: Any) -> None:
        while True:
            request, header = service.handle.service_take_request(service.srv_type.Request)
            if header is None:
                return
            service.send_response(service.callback(request, service.srv_type.Response()),
                                  header)

    def close(self) -> None:
        """Release the entities (before the node is destroyed)."""
        if self._stack is not None:
            self._stack.close()
            self._stack = None
        self._entities = None
        self._wake.destroy()
