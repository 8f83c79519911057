"""The plant's ground-truth messages, packed from a :class:`~omni_humanoid_sim.physics.PlantState`.

Raw CDR (:mod:`omni_humanoid_ros.cdr`): they are the 250 Hz streams the sensor models read.
Every stamp is the physics time of the state.
"""

from __future__ import annotations

from omni_humanoid_ros import cdr
from omni_humanoid_ros.conversions import BODY_FRAME, WORLD_FRAME
from omni_humanoid_sim.physics import MecanumPlant, PlantState

_ZERO_COVARIANCE = (0.0,) * 36


def joint_state_bytes(state: PlantState, stamp_ns: int) -> bytes:
    """/sim/joint_states: every joint's position, velocity and applied effort."""
    return cdr.encode_joint_state(cdr.JointStateData(
        stamp_ns, state.joint_names, tuple(state.joint_positions_rad.tolist()),
        tuple(state.joint_velocities_rad_s.tolist()), tuple(state.joint_efforts_nm.tolist())))


def all_joint_states_bytes(plant: MecanumPlant, stamp_ns: int) -> bytes:
    """/joint_states: every non-fixed joint of the URDF (rollers included), position and
    velocity, for a display's robot_state_publisher."""
    positions, velocities = plant.all_joint_states()
    return cdr.encode_joint_state(cdr.JointStateData(
        stamp_ns, plant.all_joint_names, tuple(positions.tolist()), tuple(velocities.tolist())))


def ground_truth_bytes(state: PlantState, stamp_ns: int) -> bytes:
    """/sim/ground_truth: the chassis pose in odom and its twist in base_link (REP-105)."""
    return cdr.encode_odometry(cdr.OdometryData(
        stamp_ns, WORLD_FRAME, BODY_FRAME,
        (*state.position_m.tolist(), *state.orientation_xyzw.tolist()), _ZERO_COVARIANCE,
        (*state.linear_velocity_body_m_s.tolist(), *state.angular_velocity_body_rad_s.tolist()),
        _ZERO_COVARIANCE))
