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
from collections.abc import Callable

from omni_humanoid_control.acceleration_loop_node import AccelerationLoopNode
from omni_humanoid_control.arm_controller_node import ArmControllerNode
from omni_humanoid_control.fusion_observer_node import FusionObserverNode
from omni_humanoid_control.pid_baseline_node import PidBaselineNode
from omni_humanoid_control.position_loop_node import PositionLoopNode
from omni_humanoid_control.velocity_loop_node import VelocityLoopNode
from omni_humanoid_ros.node_main import run_nodes
from omni_humanoid_ros.runtime import LeanNode
from omni_humanoid_sim.encoders_node import EncodersNode
from omni_humanoid_sim.imu_node import ImuNode
from omni_humanoid_sim.plant_node import PlantNode

#: The nodes that can share a process, by executable name.
NODES: dict[str, Callable[[], LeanNode]] = {
    "plant": PlantNode, "encoders": EncodersNode, "imu": ImuNode,
    "fusion_observer": FusionObserverNode, "position_loop": PositionLoopNode,
    "velocity_loop": VelocityLoopNode, "acceleration_loop": AccelerationLoopNode,
    "pid_baseline": PidBaselineNode, "arm_controller": ArmControllerNode,
}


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
    return run_nodes([NODES[n] for n in names], [args[0], *args[split:]])


if __name__ == "__main__":
    raise SystemExit(main())
