"""Every node of the package, in one table: executable, code, parameters, run modes, topics.

:data:`NODES` is the one list the rest derives from: setup.py's console scripts
(test_node_registry.py checks they agree), the nodes ``run --compose`` can put in one
process (``harness/composed.py``), the node set and lockstep list of a run
(``harness/stack.py``), the parameter files (``harness/param_files.py``) and the README's
node table (``harness/node_table.py``). A node's module is imported only to create the node
(:meth:`NodeInfo.load_class`), so reading this table loads neither rclpy nor a node module.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

from omni_humanoid_control.config import (
    AccelerationLoopConfig,
    ArmControllerConfig,
    FusionObserverConfig,
    PidBaselineConfig,
    PositionLoopConfig,
    VelocityLoopConfig,
)
from omni_humanoid_core.param_schema import NodeConfig
from omni_humanoid_ros import topics as t
from omni_humanoid_ros.topics import Topic
from omni_humanoid_sim.config import EncodersConfig, ImuConfig, PlantNodeConfig
from omni_humanoid_tools.config import FoxgloveBridgeConfig, RecorderConfig

if TYPE_CHECKING:
    from omni_humanoid_ros.runtime import LeanNode

#: The harness's console script, the one executable that is not a node.
CLI_EXECUTABLE = "omni-humanoid"
CLI_ENTRY_POINT = "omni_humanoid_tools.harness.cli:main"
#: ``controllers`` of a node every run starts, whichever the controller.
EVERY_RUN = ("cascade", "pid")


@dataclass(frozen=True)
class NodeInfo:
    """One node of the package.

    Attributes:
        executable: the console script, also the node's name and its block in the files.
        module: the node's module; its ``main`` is the console script's entry point, and
            ``python -m`` runs it too.
        class_name: the node's class in ``module``, imported by :meth:`load_class` only.
        config: the node's parameters (its config dataclass).
        param_file: the file of ``config/`` that holds the node's block.
        lockstep: it takes the ``lockstep`` parameter (docs/lockstep.md).
        composable: it can share a process with the others (``run --compose``).
        controllers: the controllers whose runs start it; none for the recorder, which the
            harness starts on its own, first.
        subscribes: the topics it subscribes (some only in a mode its role names).
        publishes: the topics it publishes.
        rate: when it publishes, for the README; ``{field}`` is replaced by the config's
            default of that field, as in ``"{rate_hz:g} Hz"``.
        role: what it does, for the README (``{field}`` as in ``rate``).
    """

    executable: str
    module: str
    class_name: str
    config: type[NodeConfig]
    param_file: str
    lockstep: bool
    composable: bool
    controllers: tuple[str, ...]
    subscribes: tuple[Topic, ...]
    publishes: tuple[Topic, ...]
    rate: str
    role: str

    @property
    def entry_point(self) -> str:
        """The console script's ``module:function``."""
        return f"{self.module}:main"

    @property
    def node_class(self) -> str:
        """The dotted path of the node's class."""
        return f"{self.module}.{self.class_name}"

    def defaults(self) -> dict[str, Any]:
        """Every parameter's default, by name."""
        return {spec.name: spec.default for spec in self.config.specs()}

    def load_class(self) -> Callable[[], LeanNode]:
        """Import the node's module and return its class (this loads rclpy)."""
        node_class = getattr(importlib.import_module(self.module), self.class_name)
        return cast("Callable[[], LeanNode]", node_class)


_LOOP_TOPICS = (t.CLOCK, t.OBSERVER_ODOM)
_GOAL_TOPICS = (t.GOAL_POINT, t.GOAL_PATH, t.GOAL_POSE, t.CMD_VEL, t.CMD_VEL_STAMPED)

#: Every node, by executable, in start order.
NODES: dict[str, NodeInfo] = {n.executable: n for n in (
    NodeInfo("plant", "omni_humanoid_sim.plant_node", "PlantNode",
          config=PlantNodeConfig, param_file="plant.yaml", lockstep=True, composable=True,
          controllers=EVERY_RUN,
          subscribes=(t.WHEEL_CMD, t.ARM_CMD, t.GOAL_REACHED, t.RECORDER_PROGRESS),
          publishes=(t.CLOCK, t.SIM_JOINT_STATES, t.GROUND_TRUTH, t.JOINT_STATES,
                     t.ROBOT_DESCRIPTION, t.DIAGNOSTICS),
          rate="physics step {time_step:g} s; `/clock` {clock_rate_hz:g} Hz, "
               "`/sim/joint_states` {joint_state_rate_hz:g} Hz, `/sim/ground_truth` "
               "{ground_truth_rate_hz:g} Hz",
          role="PyBullet, real rollers, two 3-joint arms; owns sim time; checks commands "
               "({command_timeout:g} s timeout); in lockstep waits for each tick's command and "
               "stops at the run's end (`/goal_reached` in lockstep only); with the recorder "
               "at most `lockstep_recorder_window_s` ({lockstep_recorder_window_s:g} s) past "
               "its `/recorder/progress`"),
    NodeInfo("encoders", "omni_humanoid_sim.encoders_node", "EncodersNode",
          config=EncodersConfig, param_file="sensors.yaml", lockstep=True, composable=True,
          controllers=EVERY_RUN, subscribes=(t.SIM_JOINT_STATES,),
          publishes=(t.ENCODERS, t.DIAGNOSTICS), rate="{rate_hz:g} Hz",
          role="eq 18: {pulses_per_rev}-pulse counts, seeded missed pulses; "
               "`~/reset_counters`"),
    NodeInfo("imu", "omni_humanoid_sim.imu_node", "ImuNode",
          config=ImuConfig, param_file="sensors.yaml", lockstep=True, composable=True,
          controllers=EVERY_RUN, subscribes=(t.GROUND_TRUTH,),
          publishes=(t.IMU, t.DIAGNOSTICS), rate="{rate_hz:g} Hz",
          role="gyro, accelerometer, absolute yaw (the paper's inclinometer), seeded noise"),
    NodeInfo("fusion_observer", "omni_humanoid_control.fusion_observer_node", "FusionObserverNode",
          config=FusionObserverConfig, param_file="observer.yaml", lockstep=True,
          composable=True, controllers=EVERY_RUN, subscribes=(t.ENCODERS, t.IMU),
          publishes=(t.OBSERVER_ODOM, t.OBSERVER_ACCEL, t.ODOM, t.DIAGNOSTICS),
          rate="each sensor stamp (the sensors' rate)",
          role="eqs 18-27: odometry, gyro, yaw fusion (Prop. 4, `{fusion_mode}` mode)"),
    NodeInfo("position_loop", "omni_humanoid_control.position_loop_node", "PositionLoopNode",
          config=PositionLoopConfig, param_file="cascade.yaml", lockstep=True,
          composable=True, controllers=("cascade",), subscribes=(*_LOOP_TOPICS, *_GOAL_TOPICS),
          publishes=(t.WHEEL_RATE_REF, t.REFERENCE, t.PREDICTED_POSE, t.GOAL_REACHED,
                     t.DIAGNOSTICS),
          rate="{position_rate_hz:g} Hz",
          role="Prop. 5, the outer loop (Table 1); the goal queue and velocity commands"),
    NodeInfo("velocity_loop", "omni_humanoid_control.velocity_loop_node", "VelocityLoopNode",
          config=VelocityLoopConfig, param_file="cascade.yaml", lockstep=True,
          composable=True, controllers=("cascade",),
          subscribes=(*_LOOP_TOPICS, t.WHEEL_RATE_REF, t.REFERENCE),
          publishes=(t.VELOCITY_REF, t.ACCEL_REF, t.DIAGNOSTICS),
          rate="{velocity_rate_hz:g} Hz",
          role="Prop. 6, the middle loop"),
    NodeInfo("acceleration_loop", "omni_humanoid_control.acceleration_loop_node",
          "AccelerationLoopNode",
          config=AccelerationLoopConfig, param_file="cascade.yaml", lockstep=True,
          composable=True, controllers=("cascade",),
          subscribes=(*_LOOP_TOPICS, t.OBSERVER_ACCEL, t.ACCEL_REF),
          publishes=(t.ACCEL_CMD, t.WHEEL_CMD, t.DIAGNOSTICS),
          rate="{acceleration_rate_hz:g} Hz",
          role="Prop. 7, the inner loop: the wheel commands"),
    NodeInfo("pid_baseline", "omni_humanoid_control.pid_baseline_node", "PidBaselineNode",
          config=PidBaselineConfig, param_file="cascade.yaml", lockstep=True,
          composable=True, controllers=("pid",), subscribes=(*_LOOP_TOPICS, *_GOAL_TOPICS),
          publishes=(t.WHEEL_CMD, t.REFERENCE, t.GOAL_REACHED, t.DIAGNOSTICS),
          rate="{rate_hz:g} Hz",
          role="a PID in place of the three loops, same topics and limits"),
    NodeInfo("arm_controller", "omni_humanoid_control.arm_controller_node", "ArmControllerNode",
          config=ArmControllerConfig, param_file="arm.yaml", lockstep=True, composable=True,
          controllers=EVERY_RUN, subscribes=(t.CLOCK, t.ARM_TARGET, t.SIM_JOINT_STATES),
          publishes=(t.ARM_CMD, t.DIAGNOSTICS), rate="{rate_hz:g} Hz while an arm moves",
          role="Prop. 1: each arm to a Cartesian target"),
    NodeInfo("recorder", "omni_humanoid_tools.bag.recorder_node", "RecorderNode",
          config=RecorderConfig, param_file="recorder.yaml", lockstep=True, composable=False,
          controllers=(), subscribes=t.ALL_TOPICS,
          publishes=(t.DIAGNOSTICS, t.RECORDER_PROGRESS),
          rate="takes and writes what arrived every {poll_period_s:g} s of wall time",
          role="an MCAP bag of its topics, with `/tf` and `/tf_static` derived; in lockstep "
               "its progress (`/recorder/progress`)"),
    NodeInfo("foxglove_bridge", "omni_humanoid_tools.foxglove_bridge_node",
          "FoxgloveBridgeNode", config=FoxgloveBridgeConfig, param_file="foxglove_bridge.yaml",
          lockstep=False, composable=False, controllers=(), subscribes=t.ALL_TOPICS,
          publishes=(t.DIAGNOSTICS,),
          rate="forwards every {poll_period_s:g} s of wall time",
          role="the live view on {host}:{port}: Foxglove websocket, every topic, `/tf`, the "
               "URDF; best effort, outside the lockstep gate"),
)}


def console_scripts() -> list[str]:
    """setup.py's ``console_scripts``: every node's, then the harness's."""
    return [f"{n.executable} = {n.entry_point}" for n in NODES.values()] + [
        f"{CLI_EXECUTABLE} = {CLI_ENTRY_POINT}"]
