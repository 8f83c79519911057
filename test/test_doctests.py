"""Each docstring ``Example:`` is a test (docs/architecture.md#conventions-in-the-code).

The modules are found by scanning the source for ``Example:``, so a new module with an
example is covered without being listed here.
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("omni_humanoid_core", "omni_humanoid_control", "omni_humanoid_ros",
            "omni_humanoid_sim", "omni_humanoid_tools")


def _modules_with_examples() -> list[str]:
    found = []
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            if "Example:" in path.read_text(encoding="utf-8"):
                found.append(".".join(path.relative_to(REPO).with_suffix("").parts))
    return found


MODULES = _modules_with_examples()


def test_the_core_carries_examples() -> None:
    assert sum(m.startswith("omni_humanoid_core.") for m in MODULES) >= 4


@pytest.mark.parametrize("module", MODULES)
def test_docstring_examples(module: str) -> None:
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{module} mentions Example: but has no doctest"
    assert result.failed == 0
