"""REP-105 frames: the transforms of the estimate tree, the truth tree and the fixed frames.

Two trees, so the estimate and the truth never collide on /tf (docs/design.md "Frames and
units"):

* estimate: ``odom`` -> ``base_footprint`` (planar: x, y, yaw) -> ``base_link`` (straight
  up by the chassis centre's height above the floor at rest, from robot.yaml);
* truth: ``world`` -> ``ground_truth/base_footprint`` (the truth's x, y and yaw, on the
  floor) -> ``ground_truth/base_link`` (its height and the rest of its orientation: roll
  and pitch).

``world`` is the plant's world frame; :func:`world_to_odom` states where ``odom`` sits in
it. The fixed frames of the URDF (:func:`fixed_frames`) are the joints that no joint
angle moves: the IMU and the two arm bases; :func:`static_transforms` turns them into
transforms. Pure numpy: a node packs the :class:`Transform` values into messages.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from omni_humanoid_core.checks import FloatArray, finite_float, finite_vector
from omni_humanoid_core.robot_config import RobotConfig

ODOM = "odom"
BASE_FOOTPRINT = "base_footprint"
BASE_LINK = "base_link"
WORLD = "world"
TRUTH_PREFIX = "ground_truth/"
IMU_LINK = "imu_link"
TRUNK_LINK = "trunk_link"

#: Frames that are not URDF links, each documented in docs/design.md "Frames and units".
DOCUMENTED_FRAMES: tuple[str, ...] = (
    WORLD, ODOM, BASE_FOOTPRINT, TRUTH_PREFIX + BASE_FOOTPRINT, TRUTH_PREFIX + BASE_LINK)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

_IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


class FrameError(ValueError):
    """A pose or a quaternion that cannot be a frame (non-finite, zero norm)."""


@dataclass(frozen=True)
class Transform:
    """One stamped transform: ``child``'s pose in ``parent`` (tf2 convention).

    Attributes:
        parent: parent frame id.
        child: child frame id.
        stamp_ns: stamp (ns of sim time).
        translation: child origin in parent (m).
        rotation_xyzw: child orientation in parent (unit quaternion, x, y, z, w).
    """

    parent: str
    child: str
    stamp_ns: int
    translation: Vec3
    rotation_xyzw: Quat


@dataclass(frozen=True)
class FixedFrame:
    """A URDF fixed joint: ``child`` at ``xyz`` (m), turned by ``rpy`` (rad), in ``parent``."""

    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)


def arm_base_link(arm: str) -> str:
    """Link name of an arm's base (its shoulder frame), e.g. ``left_arm_base_link``."""
    return f"{arm}_base_link"


def arm_for_frame(frame_id: str, arm_names: Sequence[str]) -> str:
    """The arm whose base link is ``frame_id`` (/arm_target's header.frame_id).

    Example:
        >>> arm_for_frame("right_arm_base_link", ("left_arm", "right_arm"))
        'right_arm'

    Raises:
        FrameError: ``frame_id`` is no arm's base link.
    """
    for arm in arm_names:
        if frame_id == arm_base_link(arm):
            return arm
    expected = [arm_base_link(a) for a in arm_names]
    raise FrameError(f"frame_id {frame_id!r} is no arm base; expected one of {expected}")


def yaw_quaternion(yaw_rad: float) -> Quat:
    """(x, y, z, w) of a turn by ``yaw_rad`` about z.

    Example:
        >>> yaw_quaternion(0.0)
        (0.0, 0.0, 0.0, 1.0)
    """
    half = 0.5 * yaw_rad
    return (0.0, 0.0, math.sin(half), math.cos(half))


def rpy_quaternion(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """(x, y, z, w) of the URDF rotation ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def quaternion_multiply(a: Sequence[float], b: Sequence[float]) -> Quat:
    """Hamilton product ``a * b`` of two (x, y, z, w) quaternions (first b, then a)."""
    ax, ay, az, aw = (float(v) for v in a)
    bx, by, bz, bw = (float(v) for v in b)
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def quaternion_conjugate(q: Sequence[float]) -> Quat:
    """The inverse of a unit quaternion (x, y, z, w)."""
    return (-float(q[0]), -float(q[1]), -float(q[2]), float(q[3]))


def rotate(q: Sequence[float], v: Sequence[float]) -> Vec3:
    """``v`` (3,) turned by the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, _ = quaternion_multiply(quaternion_multiply(q, (v[0], v[1], v[2], 0.0)),
                                     quaternion_conjugate(q))
    return (x, y, z)


def quaternion_yaw(q: Sequence[float]) -> float:
    """Yaw (rad, in (-pi, pi]) of a unit quaternion (x, y, z, w), the z-y-x convention."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def unit_quaternion(q: npt.ArrayLike, name: str = "orientation_xyzw") -> Quat:
    """``q`` normalised; raises :class:`FrameError` for a non-finite or zero quaternion."""
    try:
        v = finite_vector(q, 4, name)
    except ValueError as exc:
        raise FrameError(str(exc)) from exc
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise FrameError(f"{name}: zero quaternion {v.tolist()}")
    return (float(v[0] / norm), float(v[1] / norm), float(v[2] / norm), float(v[3] / norm))


def compose(a: Transform, b: Transform) -> Transform:
    """``a`` then ``b`` (``a.child`` must be ``b.parent``): ``b.child`` in ``a.parent``."""
    if a.child != b.parent:
        raise FrameError(f"cannot compose {a.parent}->{a.child} with {b.parent}->{b.child}")
    moved = rotate(a.rotation_xyzw, b.translation)
    translation = (a.translation[0] + moved[0], a.translation[1] + moved[1],
                   a.translation[2] + moved[2])
    return Transform(a.parent, b.child, b.stamp_ns, translation,
                     quaternion_multiply(a.rotation_xyzw, b.rotation_xyzw))


def _float(value: float, name: str) -> float:
    try:
        return finite_float(value, name)
    except ValueError as exc:
        raise FrameError(str(exc)) from exc


def estimate_transforms(stamp_ns: int, x_m: float, y_m: float, yaw_rad: float,
                        base_height_m: float) -> list[Transform]:
    """The observer's planar estimate as ``odom -> base_footprint -> base_link``.

    Args:
        stamp_ns: stamp of the estimate (ns of sim time).
        x_m, y_m: position in ``odom`` (m).
        yaw_rad: heading in ``odom`` (rad, counter-clockwise).
        base_height_m: ``base_link`` above the floor (m): robot.yaml's chassis centre at rest.

    Example:
        >>> [t.child for t in estimate_transforms(0, 1.0, 2.0, 0.0, 0.11)]
        ['base_footprint', 'base_link']
    """
    x, y = _float(x_m, "x_m"), _float(y_m, "y_m")
    yaw, height = _float(yaw_rad, "yaw_rad"), _float(base_height_m, "base_height_m")
    stamp = int(stamp_ns)
    return [Transform(ODOM, BASE_FOOTPRINT, stamp, (x, y, 0.0), yaw_quaternion(yaw)),
            Transform(BASE_FOOTPRINT, BASE_LINK, stamp, (0.0, 0.0, height), _IDENTITY)]


def truth_transforms(stamp_ns: int, position_m: npt.ArrayLike, orientation_xyzw: npt.ArrayLike,
                     base_height_m: float) -> list[Transform]:
    """The plant's ground truth as ``world -> ground_truth/base_footprint -> .../base_link``.

    The footprint is the point on the floor (z = 0) below ``base_link``, turned by the
    truth's yaw; ``base_link`` above it carries the truth's height and its roll and pitch,
    so composing the two gives back ``position_m`` and ``orientation_xyzw`` exactly.

    Args:
        stamp_ns: stamp of the sample (ns of sim time).
        position_m: (3,) ``base_link`` origin in ``world`` (m).
        orientation_xyzw: (4,) ``base_link`` orientation in ``world`` (normalised here).
        base_height_m: nominal ``base_link`` height (m); the truth carries its own height,
            and a sample more than 1 m off it (a robot fallen through the floor or flung
            off it) is refused.

    Raises:
        FrameError: non-finite input, a zero quaternion or an implausible height.
    """
    try:
        p = finite_vector(position_m, 3, "position_m")
    except ValueError as exc:
        raise FrameError(str(exc)) from exc
    q = unit_quaternion(orientation_xyzw)
    height = _float(base_height_m, "base_height_m")
    if abs(float(p[2]) - height) > 1.0:
        raise FrameError(f"position_m: z {float(p[2]):.3f} m is over 1 m from the base "
                         f"height {height:.3f} m")
    yaw_q = yaw_quaternion(quaternion_yaw(q))
    tilt = quaternion_multiply(quaternion_conjugate(yaw_q), q)
    stamp = int(stamp_ns)
    footprint = TRUTH_PREFIX + BASE_FOOTPRINT
    return [Transform(WORLD, footprint, stamp, (float(p[0]), float(p[1]), 0.0), yaw_q),
            Transform(footprint, TRUTH_PREFIX + BASE_LINK, stamp, (0.0, 0.0, float(p[2])),
                      tilt)]


def world_to_odom(stamp_ns: int, plant_initial_pose: Sequence[float],
                  observer_initial_pose: Sequence[float] | None = None) -> Transform:
    """Where ``odom`` sits in ``world``, from the two start poses.

    The plant spawns ``base_link`` at ``plant_initial_pose`` (x m, y m, yaw rad) in its
    world; the observer starts its estimate at ``observer_initial_pose`` in ``odom``. At
    that instant both describe the same body, so ``T_world_odom = T_world_start
    T_odom_start^-1``. The harness gives both nodes the scenario's ``initial_pose``
    (the default here), which makes ``odom`` the world frame: the identity.

    Example:
        >>> world_to_odom(0, (1.0, 2.0, 0.5)).translation
        (0.0, 0.0, 0.0)
    """
    start = [_float(v, "plant_initial_pose") for v in plant_initial_pose]
    est = start if observer_initial_pose is None else [
        _float(v, "observer_initial_pose") for v in observer_initial_pose]
    if len(start) != 3 or len(est) != 3:
        raise FrameError("initial poses must be [x m, y m, yaw rad]")
    yaw = start[2] - est[2]
    c, s = math.cos(yaw), math.sin(yaw)
    tx = start[0] - (c * est[0] - s * est[1])
    ty = start[1] - (s * est[0] + c * est[1])
    return Transform(WORLD, ODOM, int(stamp_ns), (tx + 0.0, ty + 0.0, 0.0),
                     yaw_quaternion(yaw))


def fixed_frames(cfg: RobotConfig) -> list[FixedFrame]:
    """The URDF's fixed joints, from robot.yaml (the URDF generator writes these).

    * ``imu_link`` at the ``base_link`` origin, unrotated: the IMU model measures there
      (docs/plant.md), so its messages may name either frame;
    * ``<arm>_base_link`` on ``trunk_link`` at the shoulder (x forward, z up): the frame
      of /arm_target, from which each arm's first joint turns.
    """
    t = cfg.trunk
    frames = [FixedFrame(BASE_LINK, IMU_LINK, (0.0, 0.0, 0.0))]
    for index, arm in enumerate(cfg.arms.names):
        side = 1.0 if index == 0 else -1.0
        frames.append(FixedFrame(TRUNK_LINK, arm_base_link(arm),
                                 (0.0, side * t.shoulder_offset_y_m, t.shoulder_height_m)))
    return frames


def base_height_m(cfg: RobotConfig) -> float:
    """``base_link`` (the chassis centre) above the floor at rest (m), from robot.yaml.

    The URDF generator and the estimate tree (:func:`estimate_transforms`) both use it.
    """
    return cfg.base.chassis_bottom_height_m + cfg.base.chassis_size_m[2] / 2.0


def static_transforms(stamp_ns: int, frames: Sequence[FixedFrame]) -> list[Transform]:
    """The fixed frames as transforms (for /tf_static), in the given order."""
    return [Transform(f.parent, f.child, int(stamp_ns),
                      (float(f.xyz[0]), float(f.xyz[1]), float(f.xyz[2])),
                      rpy_quaternion(*f.rpy)) for f in frames]


def transform_matrix(t: Transform) -> FloatArray:
    """(4, 4) homogeneous matrix of ``t`` (child coordinates to parent coordinates)."""
    x, y, z, w = t.rotation_xyzw
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = t.translation
    return m
