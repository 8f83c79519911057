"""The recorder's QoS: its subscription profile per topic, and the profile's rosbag2 form.

The subscription takes each topic kind's reliability and durability, with history
``KEEP_ALL`` for reliable topics and ``KEEP_LAST(queue_depth)`` for best-effort ones, so
nothing the recorder's poll could have taken is lost. The offered profile recorded in the
bag (metadata.yaml and each channel's ``offered_qos_profiles``) is the kind's profile,
which every publisher of the package uses.
"""

from __future__ import annotations

from rclpy.qos import HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from omni_humanoid_tools.bag.metadata import QosSpec


def qos_spec(profile: QoSProfile) -> QosSpec:
    """The rosbag2 description of an rclpy profile (``system_default`` liveliness: automatic)."""
    liveliness = profile.liveliness
    default_liveliness = liveliness == LivelinessPolicy.SYSTEM_DEFAULT
    return QosSpec(
        history=profile.history.name.lower(),
        depth=profile.depth,
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=profile.deadline.nanoseconds or None,
        lifespan_ns=profile.lifespan.nanoseconds or None,
        liveliness="automatic" if default_liveliness else liveliness.name.lower(),
        liveliness_lease_ns=profile.liveliness_lease_duration.nanoseconds or None,
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def subscription_qos(offered: QoSProfile, queue_depth: int) -> QoSProfile:
    """The recorder's subscription profile for a topic whose publishers offer ``offered``."""
    reliable = offered.reliability == ReliabilityPolicy.RELIABLE
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST,
        depth=max(queue_depth, offered.depth),
        reliability=offered.reliability,
        durability=offered.durability,
    )
