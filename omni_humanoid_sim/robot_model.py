"""The robot's URDF, generated from ``config/robot.yaml`` (no dimension is typed twice).

Model (docs/plant.md):

* ``base_link``: the chassis box; its frame is at the box centre, x forward, y left.
* Four mecanum wheels ``wheel_*`` (continuous joints), wheel k centred at
  ``(L cos alpha_k, L sin alpha_k)`` at axle height r. Every axle is parallel to the body
  y axis and points outward: +y for the left wheels, -y for the right wheels, so a
  positive rate rolls a left hub towards +x and a right hub towards -x.
* Each wheel carries ``rollers_per_wheel`` passive rollers on free continuous joints.
  The roller at the bottom has its axis along the wheel's drive direction
  ``beta_k = alpha_k - 90 deg`` (for 45-degree rollers), i.e. (1, -1) for fl and rr and
  (1, 1) for rl and fr; every other roller is that one turned about the axle. The only
  velocity a roller cannot take up is along its axis, hence
  ``v_contact . beta_k = r sin(gamma) phi_dot_k``, the PHYSICAL kinematics model.
* Collision: one sphere of ``roller_radius_m`` per roller, on the roller axis. The sphere
  centres sit at :func:`roller_centre_radius_m` from the axle, chosen so that the mean
  rolling radius over one roller pitch equals r.
* A trunk on a yaw joint (held at 0 by the plant) carrying two planar 3-joint arms whose
  joints pitch about -y: at zero angle a link points forward (+x) and a positive angle
  raises it, so the arm plane is (x forward, z up) as in eqs (1)-(2).

* Frame-only links on fixed joints (:func:`omni_humanoid_core.frames.fixed_frames`):
  ``imu_link`` on ``base_link`` and ``<arm>_base_link`` on ``trunk_link`` at each shoulder,
  from which the arm's first joint turns. They carry no inertial and no shape; the plant
  loads the URDF without them (``frame_links=False``: kinematically the same robot), since
  PyBullet would give a link without an inertial a mass of 1 kg.

Run ``python -m omni_humanoid_sim.robot_model`` to regenerate the shipped
``urdf/omni_humanoid.urdf``; ``--check`` only compares.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from omni_humanoid_core import frames
from omni_humanoid_core.checks import FloatArray
from omni_humanoid_core.robot_config import (
    BaseGeometry,
    RobotConfig,
    RobotConfigError,
    load_robot_config,
)

ROBOT_NAME = "omni_humanoid"
BASE_LINK = "base_link"
TRUNK_LINK = "trunk_link"

#: Where the generated URDF is shipped, relative to the source checkout.
SHIPPED_URDF = Path(__file__).resolve().parents[1] / "urdf" / f"{ROBOT_NAME}.urdf"

#: Hub radius as a fraction of the wheel radius (hub inertia and visual only).
_HUB_RADIUS_FRACTION = 0.6


def box_inertia(mass_kg: float, size_m: Sequence[float]) -> tuple[float, float, float]:
    """Principal inertia (kg m^2) of a solid box about its centre.

    Example:
        >>> box_inertia(12.0, (1.0, 1.0, 1.0))
        (2.0, 2.0, 2.0)
    """
    x, y, z = size_m
    return (mass_kg * (y * y + z * z) / 12.0, mass_kg * (x * x + z * z) / 12.0,
            mass_kg * (x * x + y * y) / 12.0)


def cylinder_inertia(mass_kg: float, radius_m: float, length_m: float) -> tuple[float, float]:
    """(axial, transverse) inertia (kg m^2) of a solid cylinder about its centre.

    Example:
        >>> cylinder_inertia(2.0, 1.0, 0.0)
        (1.0, 0.5)
    """
    axial = mass_kg * radius_m * radius_m / 2.0
    transverse = mass_kg * (3.0 * radius_m * radius_m + length_m * length_m) / 12.0
    return axial, transverse


def sphere_inertia(mass_kg: float, radius_m: float) -> float:
    """Inertia (kg m^2) of a solid sphere about any axis through its centre (2/5 m r^2)."""
    return 0.4 * mass_kg * radius_m * radius_m


def chassis_centre_height_m(cfg: RobotConfig) -> float:
    """Height of ``base_link`` (the chassis centre) above the floor at rest (m)."""
    return frames.base_height_m(cfg)


def roller_centre_radius_m(base: BaseGeometry) -> float:
    """Distance R_c from the axle to each roller sphere's centre (m).

    The lowest sphere is at most pi/N from the bottom, so the hub height over one roller
    pitch is ``R_c cos(theta) + rho`` with theta uniform in [-pi/N, pi/N]. Its mean,
    ``R_c sinc(pi/N) + rho``, is set equal to the wheel radius r.
    """
    half_pitch = math.pi / base.rollers_per_wheel
    return (base.wheel_radius_m - base.roller_radius_m) * half_pitch / math.sin(half_pitch)


def axle_sign(alpha_rad: float) -> float:
    """+1 for a left wheel (axle along +y), -1 for a right wheel (axle along -y)."""
    return 1.0 if math.sin(alpha_rad) > 0.0 else -1.0


def bottom_roller_axis(base: BaseGeometry, alpha_rad: float) -> FloatArray:
    """(3,) unit axis, in the wheel frame, of the roller at the ground contact.

    It makes the roller angle gamma with the axle and lies along beta_k's quadrant, so
    for gamma = 45 deg it equals ``(cos beta_k, sin beta_k, 0)``.
    """
    beta = alpha_rad - math.pi / 2.0
    gamma = base.roller_angle_rad
    return np.array([
        math.copysign(math.sin(gamma), math.cos(beta)),
        math.copysign(math.cos(gamma), math.sin(beta)),
        0.0,
    ])


def _rot_y(angle_rad: float) -> FloatArray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def roller_frames(base: BaseGeometry, alpha_rad: float) -> list[tuple[FloatArray, FloatArray]]:
    """Each roller's (position (3,) m, rotation (3, 3)) in its wheel's frame.

    Roller j sits at angle ``2 pi j / N`` about the axle from the bottom. Its frame has x
    pointing radially outward and z along the roller axis (the joint axis).
    """
    radius = roller_centre_radius_m(base)
    axis0 = bottom_roller_axis(base, alpha_rad)
    down = np.array([0.0, 0.0, -1.0])
    frames = []
    for j in range(base.rollers_per_wheel):
        turn = _rot_y(2.0 * math.pi * j / base.rollers_per_wheel)
        x_axis = turn @ down
        z_axis = turn @ axis0
        rotation = np.column_stack((x_axis, np.cross(z_axis, x_axis), z_axis))
        frames.append((radius * x_axis, rotation))
    return frames


def rotation_to_rpy(rotation: FloatArray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (rad) of a rotation matrix ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    At pitch = +-90 deg (gimbal lock) roll is set to 0 and yaw carries the rest.
    """
    r = np.asarray(rotation, dtype=np.float64)
    if abs(r[2, 0]) >= 1.0 - 1e-12:
        pitch = -math.copysign(math.pi / 2.0, r[2, 0])
        return 0.0, pitch, math.atan2(-r[0, 1], r[1, 1])
    pitch = math.asin(-r[2, 0])
    return math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])


def wheel_link(wheel: str) -> str:
    """Link name of a wheel hub, e.g. ``wheel_fl_link``."""
    return f"{wheel}_link"


def roller_joint(wheel: str, index: int) -> str:
    """Joint name of roller ``index`` on ``wheel``, e.g. ``wheel_fl_roller_3``."""
    return f"{wheel}_roller_{index}"


def _num(value: float) -> str:
    text = f"{value:.9g}"
    return "0" if text == "-0" else text


def _vec(values: Sequence[float]) -> str:
    return " ".join(_num(v) for v in values)


def _inertial(mass_kg: float, inertia: Sequence[float], xyz: Sequence[float] = (0, 0, 0),
              rpy: Sequence[float] = (0, 0, 0)) -> str:
    ixx, iyy, izz = inertia
    return (
        f'    <inertial>\n      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
        f'      <mass value="{_num(mass_kg)}"/>\n'
        f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0"'
        f' izz="{_num(izz)}"/>\n    </inertial>\n'
    )


def _shape(kind: str, geometry: str, xyz: Sequence[float] = (0, 0, 0),
           rpy: Sequence[float] = (0, 0, 0)) -> str:
    return (
        f'    <{kind}>\n      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
        f"      <geometry>{geometry}</geometry>\n    </{kind}>\n"
    )


def _link(name: str, body: str) -> str:
    return f"  <link name={quoteattr(name)}>\n{body}  </link>\n"


def _joint(name: str, kind: str, parent: str, child: str, xyz: Sequence[float],
           rpy: Sequence[float] = (0, 0, 0), axis: Sequence[float] = (0, 0, 1),
           extra: str = "") -> str:
    return (
        f"  <joint name={quoteattr(name)} type={quoteattr(kind)}>\n"
        f"    <parent link={quoteattr(parent)}/>\n    <child link={quoteattr(child)}/>\n"
        f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
        f'    <axis xyz="{_vec(axis)}"/>\n{extra}  </joint>\n'
    )


def _base_xml(cfg: RobotConfig) -> str:
    b = cfg.base
    box = f'<box size="{_vec(b.chassis_size_m)}"/>'
    parts = [_link(BASE_LINK, _inertial(b.chassis_mass_kg, box_inertia(b.chassis_mass_kg,
                                                                         b.chassis_size_m))
                   + _shape("visual", box) + _shape("collision", box))]
    axle_z = b.wheel_radius_m - chassis_centre_height_m(cfg)
    hub_radius = _HUB_RADIUS_FRACTION * b.wheel_radius_m
    hub_axial, hub_transverse = cylinder_inertia(b.wheel_mass_kg, hub_radius, b.wheel_width_m)
    hub_geometry = f'<cylinder radius="{_num(hub_radius)}" length="{_num(b.wheel_width_m)}"/>'
    roller_i = sphere_inertia(b.roller_mass_kg, b.roller_radius_m)
    sphere = f'<sphere radius="{_num(b.roller_radius_m)}"/>'
    wheel_limit = (
        f'    <limit effort="{_num(b.max_wheel_torque_nm)}"'
        f' velocity="{_num(b.max_wheel_speed_rad_s)}"/>\n'
    )
    roller_dynamics = (
        f'    <dynamics damping="{_num(b.roller_joint_damping_nms)}" friction="0"/>\n'
    )
    for wheel, alpha in zip(b.wheel_names, b.wheel_angles_rad, strict=True):
        sign = axle_sign(alpha)
        centre = (b.wheel_center_distance_m * math.cos(alpha),
                  b.wheel_center_distance_m * math.sin(alpha), axle_z)
        hub = _inertial(b.wheel_mass_kg, (hub_transverse, hub_axial, hub_transverse))
        hub += _shape("visual", hub_geometry, rpy=(math.pi / 2.0, 0.0, 0.0))
        parts.append(_link(wheel_link(wheel), hub))
        parts.append(_joint(wheel, "continuous", BASE_LINK, wheel_link(wheel), centre,
                            axis=(0.0, sign, 0.0), extra=wheel_limit))
        for j, (position, rotation) in enumerate(roller_frames(b, alpha)):
            name = roller_joint(wheel, j)
            body = _inertial(b.roller_mass_kg, (roller_i, roller_i, roller_i))
            body += _shape("visual", sphere) + _shape("collision", sphere)
            parts.append(_link(f"{name}_link", body))
            parts.append(_joint(name, "continuous", wheel_link(wheel), f"{name}_link",
                                position.tolist(), rpy=rotation_to_rpy(rotation),
                                extra=roller_dynamics))
    return "".join(parts)


def _frame_links_xml(cfg: RobotConfig, parent: str) -> str:
    """The frame-only links whose fixed joints hang from ``parent``."""
    return "".join(
        _link(f.child, "") + _joint(f"{f.child}_joint", "fixed", f.parent, f.child, f.xyz,
                                    f.rpy)
        for f in frames.fixed_frames(cfg) if f.parent == parent)


def _upper_body_xml(cfg: RobotConfig, frame_links: bool) -> str:
    t, a = cfg.trunk, cfg.arms
    trunk_axial, trunk_transverse = cylinder_inertia(t.mass_kg, t.radius_m, t.height_m)
    trunk_geometry = f'<cylinder radius="{_num(t.radius_m)}" length="{_num(t.height_m)}"/>'
    mid = (0.0, 0.0, t.height_m / 2.0)
    body = _inertial(t.mass_kg, (trunk_transverse, trunk_transverse, trunk_axial), xyz=mid)
    body += _shape("visual", trunk_geometry, xyz=mid) + _shape("collision", trunk_geometry,
                                                             xyz=mid)
    parts = [_link(TRUNK_LINK, body)]
    yaw_limit = (f'    <limit lower="{_num(-math.pi)}" upper="{_num(math.pi)}"'
                 f' effort="{_num(t.max_yaw_torque_nm)}" velocity="1"/>\n')
    parts.append(_joint(t.yaw_joint, "revolute", BASE_LINK, TRUNK_LINK,
                        (0.0, 0.0, cfg.base.chassis_size_m[2] / 2.0), extra=yaw_limit))
    if frame_links:
        parts.append(_frame_links_xml(cfg, TRUNK_LINK))
    along_x = (0.0, math.pi / 2.0, 0.0)
    for arm_index, arm in enumerate(a.names):
        side = 1.0 if arm_index == 0 else -1.0
        parent = frames.arm_base_link(arm) if frame_links else TRUNK_LINK
        origin: tuple[float, float, float] = (
            (0.0, 0.0, 0.0) if frame_links
            else (0.0, side * t.shoulder_offset_y_m, t.shoulder_height_m))
        for joint, length, mass, (low, high) in zip(
            a.joint_names(arm), a.link_lengths_m, a.link_masses_kg, a.joint_limits_rad,
            strict=True,
        ):
            axial, transverse = cylinder_inertia(mass, a.link_radius_m, length)
            geometry = f'<cylinder radius="{_num(a.link_radius_m)}" length="{_num(length)}"/>'
            centre = (length / 2.0, 0.0, 0.0)
            link_body = _inertial(mass, (axial, transverse, transverse), xyz=centre)
            link_body += _shape("visual", geometry, centre, along_x)
            link_body += _shape("collision", geometry, centre, along_x)
            parts.append(_link(f"{joint}_link", link_body))
            limit = (f'    <limit lower="{_num(low)}" upper="{_num(high)}"'
                     f' effort="{_num(a.max_joint_torque_nm)}"'
                     f' velocity="{_num(a.max_joint_speed_rad_s)}"/>\n')
            parts.append(_joint(joint, "revolute", parent, f"{joint}_link", origin,
                                axis=(0.0, -1.0, 0.0), extra=limit))
            parent, origin = f"{joint}_link", (length, 0.0, 0.0)
    return "".join(parts)


def build_urdf(cfg: RobotConfig, *, frame_links: bool = True) -> str:
    """The complete URDF text for ``cfg`` (deterministic: same config, same text).

    Args:
        cfg: the robot description.
        frame_links: include the frame-only links (``imu_link``, the arm bases) on their
            fixed joints; the plant's physics model leaves them out.
    """
    header = (
        '<?xml version="1.0"?>\n'
        f"<!-- Generated by omni_humanoid_sim.robot_model from {Path(cfg.source).name}."
        " Do not edit: run `python -m omni_humanoid_sim.robot_model`. -->\n"
        f"<robot name={quoteattr(ROBOT_NAME)}>\n"
    )
    base = _base_xml(cfg) + (_frame_links_xml(cfg, BASE_LINK) if frame_links else "")
    return header + base + _upper_body_xml(cfg, frame_links) + "</robot>\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the URDF; returns the exit code."""
    parser = argparse.ArgumentParser(description="Generate the omni_humanoid URDF.")
    parser.add_argument("--config", default=None, help="robot.yaml (default: the package's)")
    parser.add_argument("--output", type=Path, default=SHIPPED_URDF, help="URDF to write")
    parser.add_argument("--check", action="store_true",
                        help="only report whether the file matches; exit 1 if not")
    args = parser.parse_args(argv)
    try:
        text = build_urdf(load_robot_config(args.config))
    except RobotConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.check:
        same = args.output.is_file() and args.output.read_text() == text
        print(f"{args.output}: {'up to date' if same else 'differs from robot.yaml'}")
        return 0 if same else 1
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
