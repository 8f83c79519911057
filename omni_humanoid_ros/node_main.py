"""The one ``main`` every node shares: init, spin, clean shutdown (rclpy side)."""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from omni_humanoid_core.param_schema import ParameterError
from omni_humanoid_core.robot_config import RobotConfigError
from omni_humanoid_ros.runtime import LeanNode, NodeRuntime
from omni_humanoid_ros.scheduling import SCHED_POLICY_ENV, apply_sched_policy


def run_node(factory: Callable[[], LeanNode], args: list[str] | None = None) -> int:
    """Create the node with ``factory`` and spin it until SIGINT/SIGTERM or shutdown.

    See :func:`run_nodes`; this is its one-node case, every executable's ``main``."""
    return run_nodes([factory], args)


def run_nodes(factories: Sequence[Callable[[], LeanNode]], args: list[str] | None = None
              ) -> int:
    """Create the nodes with ``factories`` and spin them in one runtime until
    SIGINT/SIGTERM or shutdown (several: ``omni-humanoid run --compose``).

    The node runs on :class:`~omni_humanoid_ros.runtime.NodeRuntime` (no rclpy executor).
    A signal ends the loop within ``runtime.MAX_WAIT_S``, after the running callback.

    ``use_sim_time`` defaults to true (docs/design.md#nodes); a later ``-p use_sim_time:=false``
    on the command line overrides it. A bad parameter or robot config is reported on
    stderr and gives exit code 2, not a traceback. Returns the process exit code (a node
    may set ``exit_code`` to end the process with an error of its own, e.g. the plant's
    lockstep timeout). ``OMNI_HUMANOID_SCHED_POLICY`` (:data:`SCHED_POLICY_ENV`), if
    set, is applied first; a bad value also gives exit code 2.
    """
    try:
        policy = apply_sched_policy(os.environ.get(SCHED_POLICY_ENV))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    argv = list(sys.argv if args is None else args)
    argv[1:1] = ["--ros-args", "-p", "use_sim_time:=true", "--"]
    # SIGINT/SIGTERM only set a flag that the loop reads after its wait: rclpy's own
    # handlers would raise KeyboardInterrupt wherever the main thread is.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: stop.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[LeanNode] = []
    runtime: NodeRuntime | None = None
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
        runtime = NodeRuntime(*nodes)
        if policy is not None:
            nodes[0].get_logger().info(f"scheduling policy {policy} ({SCHED_POLICY_ENV})")
        while not stop and all(n.exit_code is None for n in nodes):
            if not runtime.spin_once():  # the context was shut down
                break
        code = next((n.exit_code for n in nodes if n.exit_code is not None), 0)
    except (ParameterError, RobotConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if runtime is not None:
            runtime.close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
