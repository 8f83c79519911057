"""Named QoS profiles used across the package (docs/design.md#qos).

In lockstep (every node's ``lockstep`` parameter) the streams of the control chain must
lose nothing and must reach a node that starts late: sensor and command topics are then
reliable and transient local with a deep history (:data:`LOCKSTEP_QOS`). Such publishers
still match the default best-effort or volatile subscribers of other tools.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from omni_humanoid_core.recording_progress import LOCKSTEP_HISTORY_DEPTH
from omni_humanoid_ros.topics import QosKind

#: Sensor streams (/encoders, /imu, /sim/joint_states): best effort, keep last 5.
SENSOR_QOS: QoSProfile = qos_profile_sensor_data

#: Commands, references and state between nodes: reliable, keep last 100. The depth is
#: what a reliable publisher can still resend to a reader that stalled: at 250 Hz, 10
#: samples were 40 ms, and a recorder starved for 80 ms lost 20 /wheel_cmd
#: (test_faults.py cases 22-24); 100 are 0.4 s.
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Goals (/goal_point, /goal_reached, /arm_target): reliable, deeper queue.
GOAL_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: /goal_path: transient local, so a late subscriber still receives the route.
PATH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: /clock as published by the plant: best effort, keep last 1, as rclpy's time source
#: subscribes it.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


#: Sensor and command streams in lockstep: reliable, transient local, keep last 100. With
#: the recorder's gate no stream has more than 51 messages the recorder has not taken
#: (docs/lockstep.md#nothing-lost).
LOCKSTEP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=LOCKSTEP_HISTORY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

_PROFILES: dict[QosKind, QoSProfile] = {
    QosKind.SENSOR: SENSOR_QOS,
    QosKind.COMMAND: COMMAND_QOS,
    QosKind.GOAL: GOAL_QOS,
    QosKind.PATH: PATH_QOS,
    QosKind.CLOCK: CLOCK_QOS,
}


def profile_for(kind: QosKind, *, lockstep: bool = False) -> QoSProfile:
    """The QoS profile for a topic's :class:`omni_humanoid_ros.topics.QosKind`.

    With ``lockstep``, sensor, command and clock topics get :data:`LOCKSTEP_QOS`.
    """
    if lockstep and kind in (QosKind.SENSOR, QosKind.COMMAND, QosKind.CLOCK):
        return LOCKSTEP_QOS
    return _PROFILES[kind]
