"""The PyBullet plant without ROS: a mecanum humanoid on a flat floor (docs/plant.md).

:class:`MecanumPlant` owns one ``BulletClient`` in DIRECT mode (never the global
connection), loads the URDF generated from robot.yaml, and advances by explicit
``stepSimulation()`` calls of a fixed time step. The base is never moved kinematically:
the wheels are velocity servos with the motor's torque and speed limits, the rollers are
free joints, and every motion of the chassis comes from roller-floor contacts.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
import pybullet as pb
from numpy.typing import ArrayLike
from pybullet_utils import bullet_client

from omni_humanoid_core.checks import FloatArray, all_finite
from omni_humanoid_core.robot_config import RobotConfig
from omni_humanoid_sim import robot_model
from omni_humanoid_sim.config import PlantSettings


@dataclass(frozen=True)
class PlantState:
    """A snapshot of the true state.

    Attributes:
        time_s: simulated time since the start (s).
        position_m: (3,) ``base_link`` origin in ``odom`` (m).
        orientation_xyzw: (4,) ``base_link`` orientation in ``odom`` (unit quaternion).
        yaw_rad: heading of ``base_link`` (rad, in (-pi, pi]).
        linear_velocity_body_m_s: (3,) velocity of the ``base_link`` origin, in base_link.
        angular_velocity_body_rad_s: (3,) angular velocity, in base_link.
        joint_names: the reported joints: wheels, trunk yaw, then the arm joints.
        joint_positions_rad: (n,) joint angles (rad; wheels are not wrapped).
        joint_velocities_rad_s: (n,) joint rates (rad/s).
        joint_efforts_nm: (n,) motor torques applied in the last step (N m).
    """

    time_s: float
    position_m: FloatArray
    orientation_xyzw: FloatArray
    yaw_rad: float
    linear_velocity_body_m_s: FloatArray
    angular_velocity_body_rad_s: FloatArray
    joint_names: tuple[str, ...]
    joint_positions_rad: FloatArray
    joint_velocities_rad_s: FloatArray
    joint_efforts_nm: FloatArray


class MecanumPlant:
    """PyBullet simulation of the robot of ``cfg``; use as a context manager or ``close()``.

    Args:
        cfg: robot description (robot.yaml).
        settings: step, solver and floor settings.
    """

    def __init__(self, cfg: RobotConfig, settings: PlantSettings | None = None) -> None:
        self.cfg = cfg
        self.settings = settings or PlantSettings()
        self._steps = 0
        self._client = bullet_client.BulletClient(connection_mode=pb.DIRECT)
        try:
            self._build()
        except Exception:
            self.close()
            raise

    # -- construction -------------------------------------------------------------------
    def _build(self) -> None:
        c, s, base = self._client, self.settings, self.cfg.base
        c.setGravity(0.0, 0.0, -s.gravity_m_s2)
        c.setPhysicsEngineParameter(
            fixedTimeStep=s.time_step_s, numSolverIterations=s.solver_iterations, numSubSteps=0,
            # Pyramid (two-direction) friction: the default cone friction converged so
            # slowly through the light rollers that the body lagged the wheels by 58 ms
            # (docs/plant.md, "Traction lag").
            enableConeFriction=0,
        )
        floor = c.createMultiBody(baseMass=0.0,
                                  baseCollisionShapeIndex=c.createCollisionShape(pb.GEOM_PLANE))
        c.changeDynamics(floor, -1, lateralFriction=s.ground_friction)
        with tempfile.TemporaryDirectory() as tmp:
            urdf = Path(tmp) / f"{robot_model.ROBOT_NAME}.urdf"
            urdf.write_text(robot_model.build_urdf(self.cfg, frame_links=False))
            # Inertia from the file (not from the collision shapes); no self collision.
            self._body = c.loadURDF(str(urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE)
        joints = {c.getJointInfo(self._body, i)[1].decode(): i
                  for i in range(c.getNumJoints(self._body))}
        arm_names = tuple(n for arm in self.cfg.arms.names
                          for n in self.cfg.arms.joint_names(arm))
        self.wheel_names: tuple[str, ...] = base.wheel_names
        self.arm_joint_names: tuple[str, ...] = arm_names
        self.joint_names: tuple[str, ...] = (*base.wheel_names, self.cfg.trunk.yaw_joint,
                                             *arm_names)
        self._wheels = [joints[n] for n in base.wheel_names]
        self._arms = {n: joints[n] for n in arm_names}
        self._arm_limits = {
            name: limits for arm in self.cfg.arms.names
            for name, limits in zip(self.cfg.arms.joint_names(arm),
                                    self.cfg.arms.joint_limits_rad, strict=True)
        }
        self._trunk = joints[self.cfg.trunk.yaw_joint]
        self._reported = [joints[n] for n in self.joint_names]
        rollers = [i for n, i in joints.items() if n not in self.joint_names]
        #: Every joint of the model (none is fixed), in URDF order: /joint_states.
        self.all_joint_names: tuple[str, ...] = tuple(sorted(joints, key=joints.__getitem__))
        # No artificial air drag on any link: losses come from contacts and the motors.
        for link in range(-1, c.getNumJoints(self._body)):
            c.changeDynamics(self._body, link, linearDamping=0.0, angularDamping=0.0)
        # The motor limit holds the wheel speed itself, not only the command: without it a
        # +-1000 rad/s command peaked at 36 rad/s (the solver overshoots the target).
        for wheel in self._wheels:
            c.changeDynamics(self._body, wheel, maxJointVelocity=base.max_wheel_speed_rad_s)
        for link in rollers:
            c.changeDynamics(
                self._body, link, lateralFriction=base.roller_friction, rollingFriction=0.0,
                spinningFriction=0.0, contactStiffness=base.roller_contact_stiffness_n_m,
                contactDamping=base.roller_contact_damping_n_s_m,
            )
        # PyBullet motorises every joint by default; rollers must spin freely.
        c.setJointMotorControlArray(self._body, rollers, pb.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * len(rollers),
                                    forces=[0.0] * len(rollers))
        c.setJointMotorControl2(self._body, self._trunk, pb.POSITION_CONTROL,
                                targetPosition=0.0, force=self.cfg.trunk.max_yaw_torque_nm)
        self._arm_targets = dict.fromkeys(arm_names, 0.0)
        self._apply_arm_targets()
        self._wheel_rates = np.zeros(4)
        self._apply_wheel_rates()
        self.reset(self.settings.initial_pose)

    # -- commands ---------------------------------------------------------------------
    def set_wheel_rates(self, rates_rad_s: ArrayLike) -> None:
        """Velocity targets (4,) rad/s, in ``wheel_names`` order, clipped to the motor limit.

        Raises:
            ValueError: for a wrong shape or a non-finite value (nothing is applied).
        """
        rates = np.asarray(rates_rad_s, dtype=np.float64)
        if rates.shape != (4,) or not all_finite(rates):
            raise ValueError(f"wheel rates must be 4 finite numbers, got {rates_rad_s!r}")
        limit = self.cfg.base.max_wheel_speed_rad_s
        clipped = np.clip(rates, -limit, limit)
        if not np.array_equal(clipped, self._wheel_rates):
            self._wheel_rates = clipped
            self._apply_wheel_rates()

    def set_arm_targets(self, positions_rad: Mapping[str, float]) -> None:
        """Position targets (rad) for some arm joints, clipped to the joint limits.

        Raises:
            ValueError: for an unknown joint or a non-finite value (nothing is applied).
        """
        for name, value in positions_rad.items():
            if name not in self._arms or not math.isfinite(value):
                raise ValueError(f"bad arm target {name!r}={value!r}")
        for name, value in positions_rad.items():
            low, high = self._arm_limits[name]
            self._arm_targets[name] = min(max(float(value), low), high)
        self._apply_arm_targets()

    def _apply_wheel_rates(self) -> None:
        torque = self.cfg.base.max_wheel_torque_nm
        self._client.setJointMotorControlArray(
            self._body, self._wheels, pb.VELOCITY_CONTROL,
            targetVelocities=self._wheel_rates.tolist(), forces=[torque] * 4,
        )

    def _apply_arm_targets(self) -> None:
        arms = self.cfg.arms
        for name, target in self._arm_targets.items():
            self._client.setJointMotorControl2(
                self._body, self._arms[name], pb.POSITION_CONTROL, targetPosition=target,
                force=arms.max_joint_torque_nm, maxVelocity=arms.max_joint_speed_rad_s,
            )

    # -- time -------------------------------------------------------------------------
    @property
    def time_step_s(self) -> float:
        """The fixed physics step (s)."""
        return self.settings.time_step_s

    @property
    def step_count(self) -> int:
        """Physics steps taken since the start or the last :meth:`reset`."""
        return self._steps

    @property
    def time_s(self) -> float:
        """Simulated time (s): ``step_count * time_step_s``, exact and monotonic."""
        return self._steps * self.settings.time_step_s

    def step(self, count: int = 1) -> None:
        """Advance ``count`` fixed steps."""
        for _ in range(count):
            self._client.stepSimulation()
        self._steps += count

    def reset(self, pose: tuple[float, float, float]) -> None:
        """Put the robot at rest at (x m, y m, yaw rad), joints at 0, and time at 0.

        The chassis height is chosen so that the lowest roller just touches the floor.
        """
        x, y, yaw = pose
        base = self.cfg.base
        touch = (robot_model.roller_centre_radius_m(base) + base.roller_radius_m
                 - base.wheel_radius_m)
        height = robot_model.chassis_centre_height_m(self.cfg) + touch
        c = self._client
        c.resetBasePositionAndOrientation(
            self._body, [x, y, height], c.getQuaternionFromEuler([0.0, 0.0, yaw])
        )
        c.resetBaseVelocity(self._body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        for joint in range(c.getNumJoints(self._body)):
            c.resetJointState(self._body, joint, 0.0, 0.0)
        self._steps = 0

    # -- state ------------------------------------------------------------------------
    def state(self) -> PlantState:
        """The true state now (REP-105: twist expressed in base_link)."""
        c = self._client
        position, orientation = c.getBasePositionAndOrientation(self._body)
        linear, angular = c.getBaseVelocity(self._body)
        world_from_body = np.array(c.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        joints = c.getJointStates(self._body, self._reported)
        return PlantState(
            time_s=self.time_s,
            position_m=np.array(position),
            orientation_xyzw=np.array(orientation),
            yaw_rad=float(c.getEulerFromQuaternion(orientation)[2]),
            linear_velocity_body_m_s=world_from_body.T @ np.array(linear),
            angular_velocity_body_rad_s=world_from_body.T @ np.array(angular),
            joint_names=self.joint_names,
            joint_positions_rad=np.array([j[0] for j in joints]),
            joint_velocities_rad_s=np.array([j[1] for j in joints]),
            joint_efforts_nm=np.array([j[3] for j in joints]),
        )

    def all_joint_states(self) -> tuple[FloatArray, FloatArray]:
        """(positions rad, velocities rad/s) of :attr:`all_joint_names`, rollers included."""
        c = self._client
        joints = c.getJointStates(self._body, range(len(self.all_joint_names)))
        return np.array([j[0] for j in joints]), np.array([j[1] for j in joints])

    # -- lifetime ---------------------------------------------------------------------
    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        client = getattr(self, "_client", None)
        if client is not None:
            with contextlib.suppress(pb.error):
                client.disconnect()
            self._client = None  # type: ignore[assignment]

    def __enter__(self) -> MecanumPlant:
        """Context-manager entry: the plant itself."""
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        """Context-manager exit: :meth:`close`."""
        self.close()
