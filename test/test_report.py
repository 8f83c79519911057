"""docs/results.md, docs/performance.md and the README's results: generated from the
stored records in docs/runs/ (omni-humanoid report), never typed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from omni_humanoid_tools.errors import BagInputError
from omni_humanoid_tools.report.pages import (
    Cells,
    Placeholders,
    render_performance,
    render_readme_results,
    render_results,
    stale_pages,
    typed_digits,
)
from omni_humanoid_tools.report.records import RUNS_DIR, load_records, plan

REPO = Path(__file__).resolve().parents[1]
RECORDS = load_records(REPO / RUNS_DIR)


def test_every_record_of_the_plan_is_stored() -> None:
    assert sorted(RECORDS) == sorted(e.name for e in plan(REPO))
    for entry in plan(REPO):
        assert RECORDS[entry.name].command == entry.command
        assert RECORDS[entry.name].kind == entry.kind


def test_the_pages_are_current_with_the_records() -> None:
    assert stale_pages(REPO) == [], "run: omni-humanoid report"


@pytest.mark.parametrize("render", [render_results, render_performance, render_readme_results])
def test_every_digit_on_the_pages_comes_from_a_record(render: object) -> None:
    text = render(RECORDS, Placeholders())  # type: ignore[operator]
    assert "N" in text
    assert typed_digits(text) == []


def test_a_typed_number_is_found() -> None:
    assert typed_digits("| cascade | N | 4.5 |") == ["| cascade | N | 4.5 |"]
    assert typed_digits("median / p95 / worst, [fig](figures/fig10_path.png)") == []


def test_cells_scale_to_the_unit_and_mark_missing_values() -> None:
    c = Cells()
    assert c.num(0.004549571, "mm") == "4.5"
    assert c.num(0.005544666347878646, "deg") == "0.32"
    assert c.num(1.3687129, "ratio") == "1.369"
    assert c.num(0.9996, "percent") == "100.0"
    assert [c.num(v, "mm") for v in (None, float("nan"), True)] == ["-", "-", "-"]
    assert c.text("a | b") == "a \\| b" and c.text(None) == "-"


def test_the_pages_show_the_stored_values() -> None:
    cascade = RECORDS["four_points_cascade"].data
    text = render_results(RECORDS, Cells())
    row = next(line for line in text.splitlines() if line.startswith("| four_points_cascade |"))
    assert f"| {cascade['max_deviation_m'] * 1e3:.1f} |" in row
    assert f"| {cascade['total_time_s']:.2f} |" in row


@pytest.mark.parametrize(("body", "message"), [
    ("{not json", "not a JSON record"),
    ("[1, 2]", "not a JSON object"),
    ('{"name": "x"}', "missing key 'command'"),
])
def test_a_bad_record_is_one_line_naming_the_file(tmp_path: Path, body: str,
                                                  message: str) -> None:
    (tmp_path / "x.json").write_text(body)
    with pytest.raises(BagInputError, match=message):
        load_records(tmp_path)


def test_a_record_named_for_another_file_is_refused(tmp_path: Path) -> None:
    body = {"name": "y", "kind": "run", "command": "", "commit": "", "date": "", "data": {}}
    (tmp_path / "x.json").write_text(json.dumps(body))
    with pytest.raises(BagInputError, match="do not match the file"):
        load_records(tmp_path)


def test_report_check_passes_and_store_refuses_an_unknown_name() -> None:
    cli = [sys.executable, "-m", "omni_humanoid_tools.harness.cli", "report"]
    ok = subprocess.run([*cli, "--check"], capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([*cli, "--store", "nonsense", "/tmp"], capture_output=True,
                         text=True, check=False)
    assert bad.returncode == 2 and "NAME is one of" in bad.stderr
