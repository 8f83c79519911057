"""Every topic of the package: name, message type and QoS kind, in one place.

Nodes, the recorder and the analysis all take names from here, so the table of
docs/design.md#topics has exactly one implementation.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from enum import Enum
from typing import Any


class QosKind(Enum):
    """Which named profile of :mod:`omni_humanoid_ros.qos` a topic uses."""

    SENSOR = "sensor"    # best effort, keep last 5
    COMMAND = "command"  # reliable, keep last 100
    GOAL = "goal"        # reliable, keep last 100
    PATH = "path"        # reliable, transient local, keep last 1
    CLOCK = "clock"      # best effort, keep last 1


@dataclass(frozen=True)
class Topic:
    """A topic name, its ROS type (``pkg/msg/Type``) and its QoS kind."""

    name: str
    type: str
    qos: QosKind


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", QosKind.CLOCK)
GROUND_TRUTH = Topic("/sim/ground_truth", "nav_msgs/msg/Odometry", QosKind.COMMAND)
SIM_JOINT_STATES = Topic("/sim/joint_states", "sensor_msgs/msg/JointState", QosKind.SENSOR)
ENCODERS = Topic("/encoders", "sensor_msgs/msg/JointState", QosKind.SENSOR)
IMU = Topic("/imu", "sensor_msgs/msg/Imu", QosKind.SENSOR)
OBSERVER_ODOM = Topic("/observer/odom", "nav_msgs/msg/Odometry", QosKind.COMMAND)
# The mobile-base interfaces: /odom (the observer's estimate, odom -> base_footprint), the
# URDF (published once, transient local) and every joint of it (docs/design.md "Topics").
ODOM = Topic("/odom", "nav_msgs/msg/Odometry", QosKind.COMMAND)
ROBOT_DESCRIPTION = Topic("/robot_description", "std_msgs/msg/String", QosKind.PATH)
JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState", QosKind.SENSOR)
OBSERVER_ACCEL = Topic("/observer/accel", "geometry_msgs/msg/AccelStamped", QosKind.COMMAND)
# Cascade references (docs/design.md "Topics"), in Table 1's order:
# position_loop -> WHEEL_RATE_REF (steps 1, 1->2) and REFERENCE (the segment's reference
# over the next period, whose velocity and acceleration are fed forward)
# -> velocity_loop -> VELOCITY_REF (step 2)
# and ACCEL_REF (2->3) -> acceleration_loop -> ACCEL_CMD (steps 3-4) and WHEEL_CMD (4->5, 5).
WHEEL_RATE_REF = Topic("/cascade/wheel_rate_ref", "sensor_msgs/msg/JointState", QosKind.COMMAND)
REFERENCE = Topic("/cascade/reference", "trajectory_msgs/msg/MultiDOFJointTrajectory",
                  QosKind.COMMAND)
PREDICTED_POSE = Topic("/cascade/predicted_pose", "geometry_msgs/msg/PoseStamped",
                       QosKind.COMMAND)
VELOCITY_REF = Topic("/cascade/velocity_ref", "geometry_msgs/msg/TwistStamped", QosKind.COMMAND)
ACCEL_REF = Topic("/cascade/accel_ref", "geometry_msgs/msg/AccelStamped", QosKind.COMMAND)
ACCEL_CMD = Topic("/cascade/accel_cmd", "geometry_msgs/msg/AccelStamped", QosKind.COMMAND)
WHEEL_CMD = Topic("/wheel_cmd", "sensor_msgs/msg/JointState", QosKind.COMMAND)
ARM_TARGET = Topic("/arm_target", "geometry_msgs/msg/PointStamped", QosKind.GOAL)
ARM_CMD = Topic("/arm_cmd", "sensor_msgs/msg/JointState", QosKind.COMMAND)
GOAL_POINT = Topic("/goal_point", "geometry_msgs/msg/PointStamped", QosKind.GOAL)
GOAL_PATH = Topic("/goal_path", "nav_msgs/msg/Path", QosKind.PATH)
GOAL_POSE = Topic("/goal_pose", "geometry_msgs/msg/PoseStamped", QosKind.GOAL)
CMD_VEL = Topic("/cmd_vel", "geometry_msgs/msg/Twist", QosKind.COMMAND)
CMD_VEL_STAMPED = Topic("/cmd_vel_stamped", "geometry_msgs/msg/TwistStamped", QosKind.COMMAND)
GOAL_REACHED = Topic("/goal_reached", "geometry_msgs/msg/PointStamped", QosKind.GOAL)
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QosKind.GOAL)
# Lockstep only: the recorder has taken every tick stream's messages stamped before this
# time (docs/lockstep.md#nothing-lost); the plant steps at most its window past it. Not
# recorded: when it is published follows the recorder's wall-clock polls.
RECORDER_PROGRESS = Topic("/recorder/progress", "rosgraph_msgs/msg/Clock", QosKind.COMMAND)

# /tf and /tf_static: tf2_msgs is not installed with the pip-only ROS, so no node subscribes
# to them; the recorder writes them from /observer/odom and /sim/ground_truth
# (omni_humanoid_ros/tf.py), and nodes publish them only where tf2_msgs is importable.
TF = Topic("/tf", "tf2_msgs/msg/TFMessage", QosKind.COMMAND)
TF_STATIC = Topic("/tf_static", "tf2_msgs/msg/TFMessage", QosKind.PATH)
#: The topics the recorder derives instead of subscribing to them (not in ALL_TOPICS).
DERIVED_TOPICS: tuple[Topic, ...] = (TF, TF_STATIC)

#: The recorder's default list: every topic above but the derived ones.
ALL_TOPICS: tuple[Topic, ...] = (
    CLOCK, GROUND_TRUTH, SIM_JOINT_STATES, ENCODERS, IMU, OBSERVER_ODOM, OBSERVER_ACCEL,
    WHEEL_RATE_REF, REFERENCE, PREDICTED_POSE, VELOCITY_REF, ACCEL_REF, ACCEL_CMD, WHEEL_CMD,
    ARM_TARGET, ARM_CMD, GOAL_POINT, GOAL_PATH, GOAL_POSE, CMD_VEL, CMD_VEL_STAMPED,
    GOAL_REACHED, DIAGNOSTICS, ODOM, ROBOT_DESCRIPTION, JOINT_STATES,
)
#: Every topic of the table: what a bag of the package may hold.
KNOWN_TOPICS: tuple[Topic, ...] = (*ALL_TOPICS, *DERIVED_TOPICS)
#: The topics between nodes that are never recorded (not in ALL_TOPICS).
UNRECORDED_TOPICS: tuple[Topic, ...] = (RECORDER_PROGRESS,)

#: The tick streams: in lockstep each publishes at every tick of its producer's rate, from
#: stamp 0, while its producer runs (docs/lockstep.md, rule 2). The recorder's progress
#: counts them (omni_humanoid_core.recording_progress). Rates at the defaults: 250 Hz
#: (the plant's and sensors' streams, the observer's, the acceleration loop's), 50 Hz
#: (/clock, the velocity loop's), 10 Hz (/joint_states, the position loop's). Not tick
#: streams: /cascade/reference (only with reference_trajectory), the goals, /cmd_vel*,
#: /arm_target and /arm_cmd (while an arm moves), /goal_reached, /diagnostics (wall
#: clock), /robot_description and /goal_path (once).
TICK_STREAMS: tuple[Topic, ...] = (
    CLOCK, GROUND_TRUTH, SIM_JOINT_STATES, ENCODERS, IMU, OBSERVER_ODOM, OBSERVER_ACCEL, ODOM,
    WHEEL_RATE_REF, PREDICTED_POSE, VELOCITY_REF, ACCEL_REF, ACCEL_CMD, WHEEL_CMD, JOINT_STATES,
)

#: The topic whose header stamps time each loop (for achieved rate and jitter).
LOOP_OUTPUT_TOPICS: dict[str, str] = {
    "position_loop": WHEEL_RATE_REF.name,
    "velocity_loop": ACCEL_REF.name,
    "acceleration_loop": ACCEL_CMD.name,
    "pid_baseline": WHEEL_CMD.name,
}


def message_class(type_name: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type`` (rosidl_runtime_py is not installed)."""
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)
