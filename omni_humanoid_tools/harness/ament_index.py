"""The package in the venv's ament index, laid out as a colcon install lays it out.

``make venv`` runs ``python -m omni_humanoid_tools.harness.ament_index .venv`` after the
editable install, which installs no data files. :func:`register` then makes, under the
prefix:

* ``share/ament_index/resource_index/packages/omni_humanoid`` (the marker ``ros2 pkg``
  and ``get_package_share_directory`` look for);
* ``share/omni_humanoid/`` with ``package.xml``, ``config/``, ``urdf/`` and ``launch/``,
  symlinks into the checkout (edits need no reinstall, as with the editable install);
* ``lib/omni_humanoid/<executable>`` for every console script of the node registry and
  the harness, symlinks to the venv's ``bin/`` scripts (where ``ros2 run`` looks).

With ``AMENT_PREFIX_PATH`` naming the venv (``export AMENT_PREFIX_PATH=$PWD/.venv``), a
ros2cli on the path then runs ``ros2 run omni_humanoid plant``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from omni_humanoid_tools.node_registry import CLI_EXECUTABLE, NODES

PACKAGE = "omni_humanoid"
#: What the share directory holds, as setup.py's data_files install it.
SHARED = ("package.xml", "config", "urdf", "launch")


def executables() -> list[str]:
    """Every console script: the nodes' (registry order), then the harness's."""
    return [*NODES, CLI_EXECUTABLE]


def _link(link: Path, target: Path) -> None:
    if link.is_symlink() or link.is_file():
        link.unlink()
    link.symlink_to(target)


def register(prefix: Path, checkout: Path) -> list[Path]:
    """Lay the package out under ``prefix``; returns what was made. Idempotent.

    Raises:
        FileNotFoundError: ``checkout`` lacks a shared file, or ``prefix/bin`` an
            executable (the editable install has not run).
    """
    prefix, checkout = prefix.resolve(), checkout.resolve()
    made = []
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text("", encoding="utf-8")
    made.append(marker)
    share = prefix / "share" / PACKAGE
    share.mkdir(parents=True, exist_ok=True)
    for name in SHARED:
        target = checkout / name
        if not target.exists():
            raise FileNotFoundError(f"{target}: not in the checkout")
        _link(share / name, target)
        made.append(share / name)
    lib = prefix / "lib" / PACKAGE
    lib.mkdir(parents=True, exist_ok=True)
    for exe in executables():
        script = prefix / "bin" / exe
        if not script.is_file():
            raise FileNotFoundError(f"{script}: no such script; run the editable install first")
        _link(lib / exe, script)
        made.append(lib / exe)
    return made


def main(argv: list[str] | None = None) -> int:
    """``python -m omni_humanoid_tools.harness.ament_index PREFIX``; exit 2 on bad input."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m omni_humanoid_tools.harness.ament_index PREFIX", file=sys.stderr)
        return 2
    try:
        made = register(Path(args[0]), Path(__file__).resolve().parents[2])
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"registered {PACKAGE} in the ament index of {Path(args[0]).resolve()} "
          f"({len(made)} entries)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
