"""Open-loop accuracy of the PyBullet plant against kinematics.py (no ROS, fast).

Wheel rates from the PHYSICAL inverse kinematics must move the body at the intended
twist: the intended components within 5 % and the unintended ones within 3 % of the speed.
"""

from __future__ import annotations

import json
from collections.abc import Iterator

import numpy as np
import pytest

from omni_humanoid_core.kinematics import BaseKinematics
from omni_humanoid_core.robot_config import load_robot_config
from omni_humanoid_sim.bench import bench_plant
from omni_humanoid_sim.config import PlantSettings
from omni_humanoid_sim.physics import MecanumPlant

CFG = load_robot_config()
KIN = BaseKinematics.from_geometry(CFG.base)
L = CFG.base.wheel_center_distance_m
SETTLE_S = 0.6
MEASURE_S = 1.5


@pytest.fixture(scope="module")
def plant() -> Iterator[MecanumPlant]:
    with MecanumPlant(CFG) as p:
        yield p


def mean_body_twist(plant: MecanumPlant, twist: tuple[float, float, float]) -> np.ndarray:
    """Command ``twist`` open loop from rest; the mean body twist after settling."""
    plant.reset((0.0, 0.0, 0.0))
    plant.set_wheel_rates(KIN.inverse(np.array(twist)))
    plant.step(round(SETTLE_S / plant.time_step_s))
    samples = []
    for _ in range(round(MEASURE_S / plant.time_step_s)):
        plant.step()
        s = plant.state()
        samples.append((*s.linear_velocity_body_m_s[:2], s.angular_velocity_body_rad_s[2]))
    return np.mean(samples, axis=0)


@pytest.mark.parametrize(
    "twist",
    [(0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.2121, 0.2121, 0.0), (0.0, 0.0, 1.2)],
    ids=["+x", "+y", "diagonal", "yaw"],
)
def test_open_loop_twist_matches_kinematics(
    plant: MecanumPlant, twist: tuple[float, float, float]
) -> None:
    wanted = np.array(twist)
    measured = mean_body_twist(plant, twist)
    # Compare in speed units: the yaw rate as the wheels' tangential speed L * wz.
    scale = np.array([1.0, 1.0, L])
    speed = float(np.linalg.norm(wanted[:2])) or abs(wanted[2]) * L
    error = (measured - wanted) * scale / speed
    intended = wanted != 0.0
    assert np.all(np.abs(error[intended]) < 0.05), f"measured {measured}, error {error}"
    assert np.all(np.abs(error[~intended]) < 0.03), f"measured {measured}, error {error}"


def test_zero_command_holds_still(plant: MecanumPlant) -> None:
    plant.reset((1.0, -2.0, 0.5))
    plant.set_wheel_rates(np.zeros(4))
    plant.step(500)
    s = plant.state()
    np.testing.assert_allclose(s.position_m[:2], [1.0, -2.0], atol=1e-3)
    assert abs(s.yaw_rad - 0.5) < 1e-3
    assert np.linalg.norm(s.linear_velocity_body_m_s) < 1e-3


def test_at_rest_the_body_creeps_and_the_encoders_miss_most_of_it(
        plant: MecanumPlant) -> None:
    """docs/plant.md, "Creep at rest": with the wheels held at 0 rad/s the solver's
    residual lets the body slide along -x at about 0.5 mm/s, while the wheels turn by
    under a fifth of that, so the odometry misses the rest. A plant that stops creeping fails
    this test: then the doc changes with it."""
    plant.reset((0.0, 0.0, 0.0))
    plant.set_wheel_rates(np.zeros(4))
    plant.step(round(2.0 / plant.time_step_s))  # settled on the tread
    start = plant.state()
    plant.step(round(20.0 / plant.time_step_s))
    end = plant.state()
    dx, dy = (end.position_m - start.position_m)[:2]
    odometry = KIN.forward(end.joint_positions_rad[:4] - start.joint_positions_rad[:4])
    print(f"\n20 s at rest: body dx {dx * 1e3:+.2f} dy {dy * 1e3:+.2f} mm, "
          f"odometry dx {odometry[0] * 1e3:+.2f} mm")
    assert -0.012 < dx < -0.006
    assert abs(dy) < 0.001
    assert 0.0 < -odometry[0] < 0.3 * -dx


def test_wheel_rates_are_clipped_and_validated(plant: MecanumPlant) -> None:
    plant.reset((0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        plant.set_wheel_rates([np.nan, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        plant.set_wheel_rates([1.0, 0.0, 0.0])
    plant.set_wheel_rates([1000.0, 0.0, 0.0, 0.0])
    plant.step(250)
    rate = plant.state().joint_velocities_rad_s[0]
    assert rate == pytest.approx(CFG.base.max_wheel_speed_rad_s, rel=0.02)


def test_wheel_speed_never_exceeds_the_motor_limit(plant: MecanumPlant) -> None:
    """The clamp holds the speed, not only the command (it peaked at 36 rad/s before)."""
    plant.reset((0.0, 0.0, 0.0))
    limit = CFG.base.max_wheel_speed_rad_s
    peak = 0.0
    for command in ([1000.0, -1000.0, 1000.0, -1000.0], [1000.0] * 4,
                    [-1000.0, -1000.0, 1000.0, 1000.0], [-1000.0] * 4):
        plant.set_wheel_rates(command)
        for _ in range(500):
            plant.step()
            peak = max(peak, float(np.max(np.abs(plant.state().joint_velocities_rad_s[:4]))))
    assert limit - 0.5 < peak <= limit + 1e-6


def test_arm_targets_are_tracked_and_clipped(plant: MecanumPlant) -> None:
    plant.reset((0.0, 0.0, 0.0))
    plant.set_arm_targets({"left_arm_shoulder": 0.5, "right_arm_elbow": 99.0})
    plant.step(1000)
    s = plant.state()
    positions = dict(zip(s.joint_names, s.joint_positions_rad, strict=True))
    assert positions["left_arm_shoulder"] == pytest.approx(0.5, abs=0.01)
    assert positions["right_arm_elbow"] == pytest.approx(CFG.arms.joint_limits_rad[1][1],
                                                         abs=0.02)
    assert abs(positions[CFG.trunk.yaw_joint]) < 0.01
    with pytest.raises(ValueError):
        plant.set_arm_targets({"nose": 0.0})
    plant.set_arm_targets({"left_arm_shoulder": 0.0, "right_arm_elbow": 0.0})


def test_settings_are_validated() -> None:
    with pytest.raises(ValueError):
        PlantSettings(time_step_s=0.0)
    with pytest.raises(ValueError):
        PlantSettings(initial_pose=(0.0, float("nan"), 0.0))


def test_bench_plant_reports_json() -> None:
    """The benchmark runs and reports (no speed assertion: the machine is shared)."""
    result = bench_plant(0.2, 0.002)
    json.dumps(result)
    assert result["steps"] == 100 and result["steps_per_s"] > 0.0
    assert result["real_time_factor"] == pytest.approx(0.2 / result["wall_s"])
    assert result["distance_driven_m"] > 0.01
