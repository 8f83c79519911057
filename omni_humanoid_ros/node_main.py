"""The one ``main`` every node shares: init, spin, clean shutdown (rclpy side)."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from omni_humanoid_control.core.robot_config import RobotConfigError
from omni_humanoid_ros.params import ParameterError


def run_node(
    factory: Callable[[], Node], args: list[str] | None = None, *, events_executor: bool = True
) -> int:
    """Create the node with ``factory`` and spin until SIGINT/SIGTERM or shutdown.

    A signal ends the spin loop within its 0.1 s timeout, after the running callback.

    ``use_sim_time`` defaults to true (DESIGN.md); a later ``-p use_sim_time:=false``
    on the command line overrides it. A bad parameter or robot config is reported on
    stderr and gives exit code 2, not a traceback. Returns the process exit code.

    ``events_executor`` picks rclpy's C++ EventsExecutor (default) over the Python
    SingleThreadedExecutor; the latter is for callbacks the events executor does not
    support (message-info callbacks of serialized subscriptions).
    """
    argv = list(sys.argv if args is None else args)
    argv[1:1] = ["--ros-args", "-p", "use_sim_time:=true", "--"]
    # SIGINT/SIGTERM only set a flag that the spin loop reads. rclpy's own handlers raise
    # KeyboardInterrupt wherever the main thread is, and inside a callback run by the C++
    # events executor that surfaced as a RuntimeError traceback and exit code 1.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node: Node | None = None
    code = 0
    try:
        node = factory()
        # The C++ events executor costs about a third of the CPU per callback of the
        # default SingleThreadedExecutor (measured here: 185 vs 630 us per message with a
        # 250 Hz timer), which decides whether the whole stack fits on two cores.
        executor = EventsExecutor() if events_executor else SingleThreadedExecutor()
        executor.add_node(node)
        # spin_once in a loop: EventsExecutor.spin() of rclpy 7.1 never fires timers here.
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=0.1)
    except (ParameterError, RobotConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
