"""The import graph follows the rooms of docs/architecture.md, and has no cycle.

Every module of the package is parsed with ``ast``; every ``import`` and ``from ...
import`` in it counts, at the top or inside a function, relative ones resolved. An import
of a package counts as an import of its ``__init__``, and ``from pkg import name`` of the
module ``pkg.name`` when there is one. Each module belongs to the deepest room of the table
"The rooms" whose folder holds it; an import between two rooms must be allowed by the
importing room's "may import" cell.
"""

from __future__ import annotations

import ast
import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ARCHITECTURE = REPO / "docs" / "architecture.md"
PACKAGES = ("omni_humanoid_core", "omni_humanoid_ros", "omni_humanoid_control",
            "omni_humanoid_sim", "omni_humanoid_tools")
#: What the core may import besides the standard library and itself; ament_index_python
#: only to find the installed config/ where there is one (``robot_config``).
CORE_THIRD_PARTY = frozenset({"numpy", "yaml", "ruckig", "ament_index_python"})

_CELL_RE = re.compile(r"`([^`]+)`")


@dataclass(frozen=True)
class Room:
    """A room of the table: its folder and the rooms it may import (None: every room)."""

    folder: str
    may_import: frozenset[str] | None

    @property
    def prefix(self) -> str:
        """The dotted module prefix of the folder: ``omni_humanoid_tools.bag``."""
        return self.folder.rstrip("/").replace("/", ".")


def read_rooms(text: str) -> dict[str, Room]:
    """The rooms of the markdown table whose header starts ``| room |`` (folder -> room).

    Raises:
        ValueError: no such table, or a "may import" cell that names no room and is
            neither ``nothing`` nor ``every room``.
    """
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("| room |")), None)
    if start is None:
        raise ValueError("no table with a '| room |' header")
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    column = header.index("may import")
    rooms = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        folder = _CELL_RE.fullmatch(cells[0])
        if folder is None:
            raise ValueError(f"the room cell {cells[0]!r} is not a `folder/`")
        cell = cells[column]
        allowed: frozenset[str] | None
        if cell == "every room":
            allowed = None
        elif cell == "nothing":
            allowed = frozenset()
        else:
            allowed = frozenset(_CELL_RE.findall(cell))
            if not allowed:
                raise ValueError(f"{folder.group(1)}: cannot read 'may import' {cell!r}")
        rooms[folder.group(1)] = Room(folder.group(1), allowed)
    return rooms


def module_files(root: Path, packages: Iterable[str]) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of ``packages`` under ``root``."""
    modules = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            modules[name] = path
    return modules


def imports_of(name: str, path: Path, known: Iterable[str]) -> set[str]:
    """The modules of ``known`` that the module ``name`` (file ``path``) imports."""
    known = set(known)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            targets = [source] + [f"{source}.{alias.name}" for alias in node.names]
        for target in targets:
            parts = target.split(".")
            while parts and ".".join(parts) not in known:
                parts.pop()
            if parts and ".".join(parts) != name:
                found.add(".".join(parts))
    return found


def room_of(module: str, rooms: Mapping[str, Room]) -> Room | None:
    """The deepest room whose folder holds ``module``."""
    holding = [r for r in rooms.values()
               if module == r.prefix or module.startswith(r.prefix + ".")]
    return max(holding, key=lambda r: len(r.prefix), default=None)


def violations(graph: Mapping[str, set[str]], rooms: Mapping[str, Room]) -> list[str]:
    """Every module outside the rooms and every import between rooms the table forbids."""
    found = []
    for module in sorted(graph):
        room = room_of(module, rooms)
        if room is None:
            found.append(f"{module} is in no room of the table")
            continue
        for target in sorted(graph[module]):
            other = room_of(target, rooms)
            if other is None or other == room or room.may_import is None:
                continue
            if other.folder not in room.may_import:
                found.append(f"{module} imports {target}: {room.folder} may not import "
                             f"{other.folder}")
    return found


def cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The import cycles: strongly connected sets of two or more modules (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in sorted(graph.get(module, ())):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == module:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return found


def import_graph(root: Path, packages: Iterable[str]) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    files = module_files(root, packages)
    return {name: imports_of(name, path, files) for name, path in files.items()}


def third_party_imports(path: Path) -> set[str]:
    """The top-level names of what a file imports outside the standard library and the
    package."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n not in PACKAGES}


ROOMS = read_rooms(ARCHITECTURE.read_text(encoding="utf-8"))
GRAPH = import_graph(REPO, PACKAGES)


def test_every_room_of_the_table_is_a_package() -> None:
    assert set(ROOMS) >= {f"{p}/" for p in PACKAGES}
    for folder in ROOMS:
        assert (REPO / folder / "__init__.py").is_file(), folder
    for room in ROOMS.values():
        assert room.may_import is None or room.may_import <= set(ROOMS), room


def test_the_table_keeps_the_core_at_the_bottom() -> None:
    # The rule itself: changing it is a decision, not an edit to make a test pass.
    core, ros = "omni_humanoid_core/", "omni_humanoid_ros/"
    assert ROOMS[core].may_import == frozenset()
    assert ROOMS[ros].may_import == {core}
    assert ROOMS["omni_humanoid_control/"].may_import == {core, ros}
    assert ROOMS["omni_humanoid_sim/"].may_import == {core, ros}
    tools = [r for f, r in ROOMS.items() if f.startswith("omni_humanoid_tools/")]
    assert len(tools) == 5
    assert all(r.may_import is None for r in tools)


def test_the_graph_is_read() -> None:
    assert set(PACKAGES) <= set(GRAPH)
    assert len(GRAPH) > 80
    assert "omni_humanoid_core.kinematics" in GRAPH["omni_humanoid_ros.conversions"]
    # An import inside a function counts: cli.py imports each command's modules there.
    assert "omni_humanoid_tools.analysis.report" in GRAPH["omni_humanoid_tools.harness.cli"]
    # ``from omni_humanoid_ros import topics`` is an import of the module topics.
    assert "omni_humanoid_ros.topics" in GRAPH["omni_humanoid_ros.qos"]


def test_imports_follow_the_rooms() -> None:
    assert violations(GRAPH, ROOMS) == []


def test_no_import_cycles() -> None:
    assert cycles(GRAPH) == []


@pytest.mark.parametrize("module", sorted(m for m in GRAPH if m.startswith(PACKAGES[0])))
def test_core_imports_only_numpy_yaml_ruckig_and_ament_index(module: str) -> None:
    path = module_files(REPO, [PACKAGES[0]])[module]
    assert third_party_imports(path) <= CORE_THIRD_PARTY


# The checker itself, on a made-up package tree.

_TABLE = """\
| room | owns | may import |
| --- | --- | --- |
| `low/` | the bottom | nothing |
| `mid/` | glue | `low/` |
| `top/` | tools | every room |
"""


def _tree(root: Path, files: Mapping[str, str]) -> dict[str, set[str]]:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return import_graph(root, ("low", "mid", "top", "stray"))


def test_checker_finds_a_forbidden_import_inside_a_function(tmp_path: Path) -> None:
    graph = _tree(tmp_path, {
        "low/__init__.py": "",
        "low/a.py": "def f():\n    from mid import b\n",
        "mid/__init__.py": "",
        "mid/b.py": "from low.a import f\nfrom . import c\n",
        "mid/c.py": "import top.leaf\n",
        "top/__init__.py": "",
        "top/e.py": "import low.a as a\n",
        "top/leaf.py": "",
        "top/sub/__init__.py": "",
        "top/sub/d.py": "from ..e import y\nfrom low import a\nimport numpy\n",
        "stray/__init__.py": "",
    })
    assert graph["mid.b"] == {"low.a", "mid", "mid.c"}
    assert graph["top.sub.d"] == {"top.e", "low", "low.a"}
    assert violations(graph, read_rooms(_TABLE)) == [
        "low.a imports mid: low/ may not import mid/",
        "low.a imports mid.b: low/ may not import mid/",
        "mid.c imports top.leaf: mid/ may not import top/",
        "stray is in no room of the table",
    ]
    assert cycles(graph) == [["low.a", "mid.b"]]


def test_checker_finds_a_longer_cycle_and_reads_the_table() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    rooms = read_rooms("intro\n\n" + _TABLE + "\nafter\n")
    assert rooms["low/"].may_import == frozenset()
    assert rooms["mid/"].may_import == {"low/"}
    assert rooms["top/"].may_import is None
    with pytest.raises(ValueError, match="cannot read 'may import'"):
        read_rooms(_TABLE.replace("`low/` |\n", "the core |\n"))
