"""Loading and validation of ``config/robot.yaml``, the single source of robot dimensions.

The plant, the kinematics core, the observer and every controller build their geometry
from :func:`load_robot_config`. Nothing else in the package hard-codes a dimension.
"""

from __future__ import annotations

import contextlib
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

PACKAGE = "omni_humanoid"
#: Gravity (m/s^2) of the simulated world: the plant's and the IMU model's default.
STANDARD_GRAVITY_M_S2 = 9.81


class RobotConfigError(ValueError):
    """Raised when robot.yaml is missing, malformed, or physically implausible."""


@dataclass(frozen=True)
class BaseGeometry:
    """Mecanum base geometry (paper Fig. 4, Def. 2).

    Attributes:
        wheel_names: joint names of the four wheels, in the paper's order k = 1..4.
        wheel_angles_rad: alpha_k, wheel-centre angles about the base centre (rad).
        wheel_center_distance_m: L, distance from the base centre to each wheel centre (m).
        wheel_radius_m: r, wheel radius to the roller envelope (m).
        roller_angle_rad: angle between roller axis and wheel axle at the contact (rad).
        roller_radius_m: radius of each roller's spherical collision shape (m); the plant
            places the sphere centres so that the mean rolling radius is r.
        roller_friction: Coulomb friction coefficient of the roller surface (PyBullet
            multiplies it with the floor's coefficient).
        roller_joint_damping_nms: viscous damping of each passive roller joint (N m s/rad).
        roller_contact_stiffness_n_m: normal stiffness of a roller's rubber tread (N/m).
        roller_contact_damping_n_s_m: normal damping of a roller's rubber tread (N s/m).
        body_axis_gains: (x, y, yaw) ratio of the plant's realised body motion to the
            geometric model's, measured by ``python -m omni_humanoid_sim.calibrate``
            (odometry calibration; 1 = the pure geometric model).
        odometry_direction_table: rows (direction rad, scale, rotation rad) of the
            observer's direction-dependent odometry correction, relative to the axis
            gains (``odometry_correction.OdometryCorrection``); empty = none.
        odometry_roller_phase_direction_table: the same, fitted on the odometry of
            ``roller_phase.RollerPhaseForward`` (the observer's
            ``odometry_roller_phase``); empty = none.
        odometry_lag_s: how far (s of motion) the compliant tread lets the body trail
            the position its wheels report, measured by the same calibration: the
            observer reports the odometry's position minus this times its velocity.
    """

    wheel_names: tuple[str, ...]
    wheel_angles_rad: tuple[float, ...]
    wheel_center_distance_m: float
    wheel_radius_m: float
    wheel_width_m: float
    wheel_mass_kg: float
    roller_angle_rad: float
    rollers_per_wheel: int
    roller_mass_kg: float
    chassis_size_m: tuple[float, float, float]
    chassis_mass_kg: float
    chassis_bottom_height_m: float
    max_wheel_speed_rad_s: float
    max_wheel_torque_nm: float
    roller_radius_m: float
    roller_friction: float
    roller_joint_damping_nms: float
    roller_contact_stiffness_n_m: float
    roller_contact_damping_n_s_m: float
    body_axis_gains: tuple[float, float, float] = (1.0, 1.0, 1.0)
    odometry_direction_table: tuple[tuple[float, float, float], ...] = ()
    odometry_roller_phase_direction_table: tuple[tuple[float, float, float], ...] = ()
    odometry_lag_s: float = 0.0


@dataclass(frozen=True)
class TrunkGeometry:
    """Trunk on top of the base, with a yaw joint and the two shoulders."""

    height_m: float
    radius_m: float
    mass_kg: float
    yaw_joint: str
    shoulder_height_m: float
    shoulder_offset_y_m: float
    max_yaw_torque_nm: float


@dataclass(frozen=True)
class ArmGeometry:
    """Planar 3-joint arm (eqs 1-5).

    Attributes:
        link_lengths_m: (l1, l2, l3) in metres.
        gear_ratios: (1, n6/n8, n1/n5): theta_i = gear_ratios[i] * phi_i (Def. 1).
    """

    names: tuple[str, ...]
    joint_suffixes: tuple[str, ...]
    link_lengths_m: tuple[float, float, float]
    link_masses_kg: tuple[float, float, float]
    link_radius_m: float
    gear_ratios: tuple[float, float, float]
    joint_limits_rad: tuple[tuple[float, float], ...]
    max_joint_torque_nm: float
    max_joint_speed_rad_s: float

    def joint_names(self, arm: str) -> tuple[str, ...]:
        """Joint names of one arm, e.g. ``left_arm_shoulder``; raises for unknown arms."""
        if arm not in self.names:
            raise RobotConfigError(f"unknown arm {arm!r}; expected one of {self.names}")
        return tuple(f"{arm}_{suffix}" for suffix in self.joint_suffixes)


@dataclass(frozen=True)
class RobotConfig:
    """The whole robot description."""

    base: BaseGeometry
    trunk: TrunkGeometry
    arms: ArmGeometry
    source: str


def default_robot_config_path() -> Path:
    """Locate robot.yaml: the installed share directory, else this source checkout.

    Order: ``share/omni_humanoid/config`` under the ament index (a colcon install),
    under ``sys.prefix`` (a pip or venv install), then ``config/`` next to this package.
    """
    candidates: list[Path] = []
    try:
        from ament_index_python.packages import (  # type: ignore[import-not-found,unused-ignore]
            PackageNotFoundError,
            get_package_share_directory,
        )

        # OSError: AMENT_PREFIX_PATH is unset (a plain venv).
        with contextlib.suppress(PackageNotFoundError, OSError):
            candidates.append(Path(get_package_share_directory(PACKAGE)) / "config")
    except ImportError:
        pass
    candidates.append(Path(__file__).resolve().parents[1] / "config")
    candidates.append(Path(sys.prefix) / "share" / PACKAGE / "config")
    for directory in candidates:
        path = directory / "robot.yaml"
        if path.is_file():
            return path
    raise RobotConfigError(
        "robot.yaml not found; looked in: " + ", ".join(str(c) for c in candidates)
    )


def _require(section: dict[str, Any], key: str, where: str) -> Any:
    if key not in section:
        raise RobotConfigError(f"{where}: missing key {key!r}")
    return section[key]


def _positive(section: dict[str, Any], key: str, where: str) -> float:
    value = float(_require(section, key, where))
    if not math.isfinite(value) or value <= 0.0:
        raise RobotConfigError(f"{where}.{key} must be a positive finite number, got {value}")
    return value


def _gains(values: Any) -> tuple[float, float, float]:
    gains = [float(v) for v in values]
    if len(gains) != 3 or not all(math.isfinite(g) and 0.5 <= g <= 1.5 for g in gains):
        raise RobotConfigError(f"base.body_axis_gains must be three numbers in [0.5, 1.5], "
                               f"got {values}")
    return (gains[0], gains[1], gains[2])


def _lag(value: Any) -> float:
    lag = float(value)
    if not (math.isfinite(lag) and 0.0 <= lag <= 0.1):
        raise RobotConfigError(f"base.odometry_lag_s must be in [0, 0.1] s, got {value!r}")
    return lag


def _direction_table(b: dict[str, Any], key: str) -> tuple[tuple[float, float, float], ...]:
    where = f"base.{key}"
    rows = b.get(key, [])
    if not isinstance(rows, list):
        raise RobotConfigError(f"{where} must be a list of [direction_deg, scale, "
                               f"rotation_deg] rows, got {rows!r}")
    table: list[tuple[float, float, float]] = []
    for row in rows:
        values = [float(v) for v in row] if isinstance(row, list) else []
        if len(values) != 3 or not all(map(math.isfinite, values)):
            raise RobotConfigError(f"{where}: each row must be 3 finite numbers, got {row!r}")
        direction, scale, rotation = values
        if not (0.0 <= direction < 360.0 and 0.9 <= scale <= 1.1 and abs(rotation) <= 5.0):
            raise RobotConfigError(f"{where}: row {row} needs direction in [0, 360), scale "
                                   "in [0.9, 1.1] and rotation within +-5 deg")
        if table and math.radians(direction) <= table[-1][0]:
            raise RobotConfigError(f"{where}: directions must increase, got {row} after "
                                   f"{math.degrees(table[-1][0]):g}")
        table.append((math.radians(direction), scale, math.radians(rotation)))
    return tuple(table)


def _section(data: dict[str, Any], key: str) -> dict[str, Any]:
    value = _require(data, key, "robot.yaml")
    if not isinstance(value, dict):
        raise RobotConfigError(f"robot.yaml: {key!r} must be a mapping")
    return value


def _parse_base(b: dict[str, Any]) -> BaseGeometry:
    names = tuple(str(n) for n in _require(b, "wheel_names", "base"))
    angles_deg = [float(a) for a in _require(b, "wheel_angles_deg", "base")]
    if len(names) != 4 or len(angles_deg) != 4:
        raise RobotConfigError("base: exactly four wheel_names and wheel_angles_deg are needed")
    roller_deg = float(_require(b, "roller_angle_deg", "base"))
    if not 0.0 < roller_deg <= 90.0:
        raise RobotConfigError(f"base.roller_angle_deg must be in (0, 90], got {roller_deg}")
    size = tuple(float(s) for s in _require(b, "chassis_size_m", "base"))
    if len(size) != 3 or min(size) <= 0.0:
        raise RobotConfigError("base.chassis_size_m must be three positive lengths")
    rollers = int(_require(b, "rollers_per_wheel", "base"))
    if rollers < 8:
        raise RobotConfigError(f"base.rollers_per_wheel must be at least 8, got {rollers}")
    roller_radius = _positive(b, "roller_radius_m", "base")
    if roller_radius >= _positive(b, "wheel_radius_m", "base"):
        raise RobotConfigError(
            f"base.roller_radius_m ({roller_radius}) must be smaller than base.wheel_radius_m"
        )
    damping = float(_require(b, "roller_joint_damping_nms", "base"))
    if not math.isfinite(damping) or damping < 0.0:
        raise RobotConfigError(
            f"base.roller_joint_damping_nms must be finite and >= 0, got {damping}"
        )
    return BaseGeometry(
        wheel_names=names,
        wheel_angles_rad=tuple(math.radians(a) for a in angles_deg),
        wheel_center_distance_m=_positive(b, "wheel_center_distance_m", "base"),
        wheel_radius_m=_positive(b, "wheel_radius_m", "base"),
        wheel_width_m=_positive(b, "wheel_width_m", "base"),
        wheel_mass_kg=_positive(b, "wheel_mass_kg", "base"),
        roller_angle_rad=math.radians(roller_deg),
        rollers_per_wheel=rollers,
        roller_mass_kg=_positive(b, "roller_mass_kg", "base"),
        chassis_size_m=(size[0], size[1], size[2]),
        chassis_mass_kg=_positive(b, "chassis_mass_kg", "base"),
        chassis_bottom_height_m=_positive(b, "chassis_bottom_height_m", "base"),
        max_wheel_speed_rad_s=_positive(b, "max_wheel_speed_rad_s", "base"),
        max_wheel_torque_nm=_positive(b, "max_wheel_torque_nm", "base"),
        roller_radius_m=roller_radius,
        roller_friction=_positive(b, "roller_friction", "base"),
        roller_joint_damping_nms=damping,
        roller_contact_stiffness_n_m=_positive(b, "roller_contact_stiffness_n_m", "base"),
        roller_contact_damping_n_s_m=_positive(b, "roller_contact_damping_n_s_m", "base"),
        body_axis_gains=_gains(b.get("body_axis_gains", [1.0, 1.0, 1.0])),
        odometry_direction_table=_direction_table(b, "odometry_direction_table_deg"),
        odometry_roller_phase_direction_table=_direction_table(
            b, "odometry_roller_phase_direction_table_deg"),
        odometry_lag_s=_lag(b.get("odometry_lag_s", 0.0)),
    )


def _parse_trunk(t: dict[str, Any]) -> TrunkGeometry:
    return TrunkGeometry(
        height_m=_positive(t, "height_m", "trunk"),
        radius_m=_positive(t, "radius_m", "trunk"),
        mass_kg=_positive(t, "mass_kg", "trunk"),
        yaw_joint=str(_require(t, "yaw_joint", "trunk")),
        shoulder_height_m=_positive(t, "shoulder_height_m", "trunk"),
        shoulder_offset_y_m=_positive(t, "shoulder_offset_y_m", "trunk"),
        max_yaw_torque_nm=_positive(t, "max_yaw_torque_nm", "trunk"),
    )


def _parse_arms(a: dict[str, Any]) -> ArmGeometry:
    lengths = tuple(float(v) for v in _require(a, "link_lengths_m", "arms"))
    masses = tuple(float(v) for v in _require(a, "link_masses_kg", "arms"))
    if len(lengths) != 3 or min(lengths) <= 0.0:
        raise RobotConfigError("arms.link_lengths_m must be three positive lengths")
    if len(masses) != 3 or min(masses) <= 0.0:
        raise RobotConfigError("arms.link_masses_kg must be three positive masses")
    teeth = _require(a, "gear_teeth", "arms")
    for key in ("n1", "n5", "n6", "n8"):
        if float(_require(teeth, key, "arms.gear_teeth")) <= 0.0:
            raise RobotConfigError(f"arms.gear_teeth.{key} must be positive")
    limits = tuple(
        (float(lo), float(hi)) for lo, hi in _require(a, "joint_limits_rad", "arms")
    )
    if len(limits) != 3 or any(lo >= hi for lo, hi in limits):
        raise RobotConfigError("arms.joint_limits_rad must be three [low, high] pairs")
    return ArmGeometry(
        names=tuple(str(n) for n in _require(a, "names", "arms")),
        joint_suffixes=tuple(str(s) for s in _require(a, "joint_suffixes", "arms")),
        link_lengths_m=(lengths[0], lengths[1], lengths[2]),
        link_masses_kg=(masses[0], masses[1], masses[2]),
        link_radius_m=_positive(a, "link_radius_m", "arms"),
        # Def. 1, eqs (3)-(5): theta0 = phi0, theta1 = (n6/n8) phi6, theta2 = (n1/n5) phi1.
        gear_ratios=(
            1.0,
            float(teeth["n6"]) / float(teeth["n8"]),
            float(teeth["n1"]) / float(teeth["n5"]),
        ),
        joint_limits_rad=limits,
        max_joint_torque_nm=_positive(a, "max_joint_torque_nm", "arms"),
        max_joint_speed_rad_s=_positive(a, "max_joint_speed_rad_s", "arms"),
    )


def parse_robot_config(data: dict[str, Any], *, source: str = "<dict>") -> RobotConfig:
    """Validate a parsed robot.yaml mapping and build the frozen description.

    Raises:
        RobotConfigError: naming the bad key, for missing or implausible values.
    """
    if not isinstance(data, dict):
        raise RobotConfigError(f"{source}: top level must be a mapping")
    return RobotConfig(base=_parse_base(_section(data, "base")),
                       trunk=_parse_trunk(_section(data, "trunk")),
                       arms=_parse_arms(_section(data, "arms")), source=source)


def load_robot_config(path: str | Path | None = None) -> RobotConfig:
    """Read and validate robot.yaml (default: :func:`default_robot_config_path`)."""
    resolved = Path(path) if path else default_robot_config_path()
    try:
        data = yaml.safe_load(resolved.read_text())
    except OSError as exc:
        raise RobotConfigError(f"cannot read robot config {resolved}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise RobotConfigError(f"{resolved} is not valid YAML: {exc}") from exc
    return parse_robot_config(data, source=str(resolved))
