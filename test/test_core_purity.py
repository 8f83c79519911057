"""The core imports neither rclpy nor pybullet (docs/architecture.md#which-way-imports-go).

Every module of ``omni_humanoid_core`` is checked, found by walking the package,
so a new core module cannot be forgotten here (mypy's strict override names the same
package: ``omni_humanoid_core.*``).
"""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import pytest

import omni_humanoid_core

CORE_MODULES = sorted(
    m.name for m in pkgutil.walk_packages(omni_humanoid_core.__path__,
                                          "omni_humanoid_core.")
)


def test_the_core_is_found() -> None:
    assert len(CORE_MODULES) >= 12


@pytest.mark.parametrize("module", CORE_MODULES)
def test_core_module_imports_no_ros_or_physics(module: str) -> None:
    # A fresh interpreter, so nothing imported by other tests can hide an import.
    code = (
        f"import sys, {module}\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'pybullet', 'pybullet_utils', 'rosidl_parser', 'omni_humanoid_ros'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "", f"{module} pulls in {out.stdout.strip()}"
