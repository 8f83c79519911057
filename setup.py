"""ament_python package definition for omni_humanoid."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "omni_humanoid"

# Executables: the same names serve `ros2 run omni_humanoid <name>` and the venv's bin/.
# The nodes' are omni_humanoid_tools/node_registry.py's, in its order, then the harness's
# (test_node_registry.py checks this list against it; setup.py imports nothing of the package).
CONSOLE_SCRIPTS = [
    "plant = omni_humanoid_sim.plant_node:main",
    "encoders = omni_humanoid_sim.encoders_node:main",
    "imu = omni_humanoid_sim.imu_node:main",
    "fusion_observer = omni_humanoid_control.fusion_observer_node:main",
    "position_loop = omni_humanoid_control.position_loop_node:main",
    "velocity_loop = omni_humanoid_control.velocity_loop_node:main",
    "acceleration_loop = omni_humanoid_control.acceleration_loop_node:main",
    "pid_baseline = omni_humanoid_control.pid_baseline_node:main",
    "arm_controller = omni_humanoid_control.arm_controller_node:main",
    "recorder = omni_humanoid_tools.bag.recorder_node:main",
    "foxglove_bridge = omni_humanoid_tools.foxglove_bridge_node:main",
    "omni-humanoid = omni_humanoid_tools.harness.cli:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["omni_humanoid_*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/urdf", glob("urdf/*.urdf")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    # sweep --executor dask; the pins are requirements-distributed.lock's.
    extras_require={"distributed": ["dask==2026.11.0", "distributed==2026.11.0"]},
    zip_safe=True,
    maintainer="omni_humanoid maintainers",
    maintainer_email="omni-humanoid@example.com",
    description="Second-order three-cascade control of a four-mecanum-wheel humanoid",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
