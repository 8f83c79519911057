"""`make venv` registers the package in the venv's ament index, as colcon lays it out."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from omni_humanoid_tools.harness.ament_index import PACKAGE, SHARED, executables, register
from omni_humanoid_tools.node_registry import NODES

REPO = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix).resolve()


def test_register_lays_out_marker_share_and_executables(tmp_path: Path) -> None:
    (tmp_path / "bin").mkdir()
    for exe in executables():
        (tmp_path / "bin" / exe).write_text("#!/bin/sh\n")
    made = register(tmp_path, REPO)
    assert (tmp_path / "share/ament_index/resource_index/packages" / PACKAGE).is_file()
    for name in SHARED:
        assert (tmp_path / "share" / PACKAGE / name).resolve() == REPO / name
    lib = tmp_path / "lib" / PACKAGE
    assert sorted(p.name for p in lib.iterdir()) == sorted([*NODES, "omni-humanoid"])
    assert "foxglove_bridge" in {p.name for p in lib.iterdir()}
    assert register(tmp_path, REPO) == made  # again: the same, no error


def test_register_refuses_a_prefix_without_the_scripts(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="run the editable install first"):
        register(tmp_path, REPO)


@pytest.mark.skipif(not (PREFIX / "share" / "ament_index" / "resource_index" / "packages"
                         / PACKAGE).is_file(), reason="not a venv made by `make venv`")
def test_the_venv_resolves_the_package_share_and_executables() -> None:
    code = (
        "import json, os\n"
        "from ament_index_python.packages import get_package_prefix, "
        "get_package_share_directory\n"
        f"share = get_package_share_directory({PACKAGE!r})\n"
        f"prefix = get_package_prefix({PACKAGE!r})\n"
        f"lib = os.path.join(prefix, 'lib', {PACKAGE!r})\n"
        "print(json.dumps({'share': share, 'prefix': prefix, 'lib': sorted(os.listdir(lib))}))\n"
    )
    env = dict(os.environ, AMENT_PREFIX_PATH=str(PREFIX))
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=60, check=True)
    found = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(found["share"]) == PREFIX / "share" / PACKAGE
    assert Path(found["prefix"]) == PREFIX
    assert found["lib"] == sorted(executables())
    for exe in executables():
        path = PREFIX / "lib" / PACKAGE / exe
        assert os.access(path, os.X_OK) and path.resolve() == (PREFIX / "bin" / exe).resolve()
    assert (PREFIX / "share" / PACKAGE / "launch" / "omni_humanoid.launch.py").is_file()
