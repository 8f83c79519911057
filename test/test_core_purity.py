"""The core imports neither rclpy nor pybullet (DESIGN.md, STYLE.md habit 1)."""

from __future__ import annotations

import subprocess
import sys

import pytest

CORE_MODULES = [
    "omni_humanoid_control.core.kinematics",
    "omni_humanoid_control.core.arm_kinematics",
    "omni_humanoid_control.core.numerics",
    "omni_humanoid_control.core.observer",
    "omni_humanoid_control.core.cascade",
    "omni_humanoid_control.core.pid",
    "omni_humanoid_control.core.goals",
    "omni_humanoid_control.core.loop_health",
    "omni_humanoid_control.core.robot_config",
]


@pytest.mark.parametrize("module", CORE_MODULES)
def test_core_module_imports_no_ros_or_physics(module: str) -> None:
    # A fresh interpreter, so nothing imported by other tests can hide an import.
    code = (
        f"import sys, {module}\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'pybullet', 'pybullet_utils', 'rosidl_parser'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "", f"{module} pulls in {out.stdout.strip()}"
