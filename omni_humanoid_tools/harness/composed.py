"""Several nodes in one process: ``omni-humanoid run --compose`` (not the default).

``python -m omni_humanoid_tools.harness.composed NODE... --ros-args ...`` creates the named
nodes (the executables' names) in one rclpy context and spins them in one
:class:`~omni_humanoid_ros.runtime.NodeRuntime`: messages between them stay in the process,
and one wake serves them all. Each node still declares its own parameters (node-named
blocks of the parameter files apply to it), topics and QoS are the same, and each one also
runs alone with ``ros2 run``. Exit code 2 for an unknown node name.
"""

from __future__ import annotations

import sys

from omni_humanoid_ros.node_main import run_nodes
from omni_humanoid_tools import node_registry
from omni_humanoid_tools.node_registry import NodeInfo

#: The nodes that can share a process, by executable name (node_registry's composable
#: ones); a node's module is imported only when it is started.
NODES: dict[str, NodeInfo] = {
    name: info for name, info in node_registry.NODES.items() if info.composable}


def main(argv: list[str] | None = None) -> int:
    """Run the nodes named before ``--ros-args``; returns the exit code."""
    args = list(sys.argv if argv is None else argv)
    split = args.index("--ros-args") if "--ros-args" in args else len(args)
    names = args[1:split]
    unknown = [n for n in names if n not in NODES]
    if unknown or not names:
        print(f"error: unknown node(s) {unknown}; known: {sorted(NODES)}" if unknown
              else "error: name the nodes to run", file=sys.stderr)
        return 2
    return run_nodes([NODES[n].load_class() for n in names], [args[0], *args[split:]])


if __name__ == "__main__":
    raise SystemExit(main())
