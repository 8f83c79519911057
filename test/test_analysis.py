"""analyze / compare / CLI on synthetic bags whose answers are known by construction."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import matplotlib.image
import numpy as np
import pytest
import synthetic_bags as syn
from synthetic_bags import Design, kinematics, write_synthetic_bag

from omni_humanoid_tools.analysis.comparison import compare
from omni_humanoid_tools.analysis.figures import FIGURE_NAMES
from omni_humanoid_tools.analysis.goal_metrics import cross_track
from omni_humanoid_tools.analysis.loop_metrics import period_statistics
from omni_humanoid_tools.analysis.metrics import compute_metrics
from omni_humanoid_tools.analysis.report import analyze, format_metrics, metrics_markdown
from omni_humanoid_tools.analysis.run_data import GoalEvent, load_run
from omni_humanoid_tools.analysis.timeline import goal_timeline
from omni_humanoid_tools.harness import cli


@pytest.fixture(scope="module")
def cascade_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Design]:
    bag_dir = tmp_path_factory.mktemp("runs") / "cascade_run"
    return bag_dir, write_synthetic_bag(bag_dir, controller="cascade")


@pytest.fixture(scope="module")
def pid_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Design]:
    bag_dir = tmp_path_factory.mktemp("runs") / "pid_run"
    return bag_dir, write_synthetic_bag(bag_dir, controller="pid", lateral=(0.05, 0.04),
                                        use_path=True)


@pytest.fixture(scope="module")
def cascade_metrics(cascade_bag: tuple[Path, Design]) -> dict[str, Any]:
    return analyze(cascade_bag[0])


def _expected_goal(design: Design, k: int) -> dict[str, float]:
    """Goal k's answers from the analytic design, on the same sample times."""
    t = design.t_s
    kin = kinematics(t, design.lateral)
    t0 = syn.START_S if k == 0 else design.reach_s[0]
    window = (t >= t0) & (t <= design.reach_s[k])
    goal_x, goal_y = syn.GOALS[k]
    # Segment 1 runs along y = 0, segment 2 along x = 1: the cross-track is |y| or |x - 1|.
    dev = np.abs(kin["y"][window]) if k == 0 else np.abs(kin["x"][window] - 1.0)
    at_reach = int(np.argmin(np.abs(t - design.reach_s[k])))
    return {
        "final_error_m": math.hypot(kin["x"][at_reach] - goal_x, kin["y"][at_reach] - goal_y),
        "max_deviation_m": float(dev.max()),
        "rms_deviation_m": float(np.sqrt(np.mean(dev**2))),
        "max_heading_deviation_rad": float(np.abs(kin["yaw"][window]).max()),
        "dev_sq_sum": float(np.sum(dev**2)),
        "samples": int(window.sum()),
    }


def test_goal_metrics(cascade_bag: tuple[Path, Design], cascade_metrics: dict[str, Any]) -> None:
    _, design = cascade_bag
    m = cascade_metrics
    assert m["goal_count"] == 2 and m["reached_count"] == 2 and m["all_reached"]
    assert m["controller"] == "cascade"
    for k, goal in enumerate(m["goals"]):
        want = _expected_goal(design, k)
        assert goal["reached"] and not goal["cancelled"]
        assert (goal["x_m"], goal["y_m"]) == syn.GOALS[k]
        assert goal["time_s"] == pytest.approx(design.reach_s[k] - syn.START_S, abs=1e-9)
        assert goal["samples"] == want["samples"]
        for key in ("final_error_m", "max_deviation_m", "rms_deviation_m",
                    "max_heading_deviation_rad"):
            assert goal[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
        # The bump peaks at mid-segment (a sample): the maximum is the amplitude itself.
        assert goal["max_deviation_m"] == pytest.approx(abs(design.lateral[k]), abs=1e-12)
    # Closed forms: the robot is (1 - cos(pi d)) / 2 short of the goal at tau = 1 - d.
    short = [(1 - math.cos(math.pi * (1 - tau))) / 2 for tau in syn.REACH_TAU]
    lateral = [abs(a) * math.sin(math.pi * tau) ** 2 for a, tau in
               zip(design.lateral, syn.REACH_TAU, strict=True)]
    for goal, d, lat in zip(m["goals"], short, lateral, strict=True):
        assert goal["final_error_m"] == pytest.approx(math.hypot(d, lat), rel=1e-9)
    assert m["goals"][0]["final_error_m"] == pytest.approx(0.006175, abs=1e-6)
    wants = [_expected_goal(design, k) for k in range(2)]
    pooled = math.sqrt(sum(w["dev_sq_sum"] for w in wants) / sum(w["samples"] for w in wants))
    assert m["rms_deviation_m"] == pytest.approx(pooled, rel=1e-9)
    assert m["max_deviation_m"] == pytest.approx(0.03, abs=1e-12)
    assert m["max_final_error_m"] == pytest.approx(max(w["final_error_m"] for w in wants))
    assert m["total_time_s"] == pytest.approx(design.reach_s[1] - syn.START_S, abs=1e-9)
    assert m["max_heading_deviation_rad"] == pytest.approx(syn.YAW_AMPLITUDE_RAD, abs=1e-12)


def test_motion_metrics(cascade_bag: tuple[Path, Design], cascade_metrics: dict[str, Any]) -> None:
    _, design = cascade_bag
    kin = kinematics(design.t_s, design.lateral)
    assert cascade_metrics["peak_speed_mps"] == pytest.approx(
        float(np.hypot(kin["vx"], kin["vy"]).max()), rel=1e-9)
    fine_t = np.linspace(syn.START_S, syn.START_S + 2 * syn.T_SEG_S, 200_001)
    fine = kinematics(fine_t, design.lateral)
    peak = float(np.hypot(fine["ax"], fine["ay"]).max())  # at a segment end
    assert cascade_metrics["peak_acceleration_mps2"] == pytest.approx(peak, rel=2e-3)
    assert cascade_metrics["max_wheel_cmd_radps"] == pytest.approx(syn.WHEEL_MAX_RADPS)
    assert cascade_metrics["duration_s"] == pytest.approx(syn.END_S)


def test_observer_metrics(
    cascade_bag: tuple[Path, Design], cascade_metrics: dict[str, Any]
) -> None:
    obs = cascade_metrics["observer"]
    t_s = cascade_bag[1].t_s
    n_total = len(t_s)
    # Every goal was reached: the observer is compared over the route only, from the
    # first goal sent to the last reached (the tail after it depends on the shutdown).
    start = cascade_metrics["start_time_s"]
    end = start + cascade_metrics["total_time_s"]
    compared = [i for i in range(0, n_total, 2) if start <= t_s[i] <= end]
    assert 0 < len(compared) < len(range(0, n_total, 2))
    first = sum(1 for i in compared if i < n_total // 2)
    second = obs["samples"] - first
    assert obs["samples"] == len(compared)
    assert obs["x_rms_m"] == pytest.approx(syn.OBSERVER_DX_M, rel=1e-9)
    assert obs["x_max_m"] == pytest.approx(syn.OBSERVER_DX_M, rel=1e-9)
    assert obs["y_rms_m"] == pytest.approx(syn.OBSERVER_DY_M, rel=1e-9)
    assert obs["y_max_m"] == pytest.approx(syn.OBSERVER_DY_M, rel=1e-9)
    a, b = syn.OBSERVER_DYAW_RAD
    assert obs["yaw_max_rad"] == pytest.approx(abs(b), rel=1e-9)
    assert obs["yaw_rms_rad"] == pytest.approx(
        math.sqrt((first * a**2 + second * b**2) / obs["samples"]), rel=1e-9)
    assert obs["position_rms_m"] == pytest.approx(math.hypot(syn.OBSERVER_DX_M,
                                                             syn.OBSERVER_DY_M), rel=1e-9)


def test_loop_metrics(cascade_metrics: dict[str, Any]) -> None:
    loops = cascade_metrics["loops"]
    assert set(loops) == set(syn.LOOPS)
    pos = loops["position_loop"]
    assert pos["output_topic"] == "/cascade/wheel_rate_ref"
    assert pos["configured_rate_hz"] == 20.0
    assert pos["achieved_rate_hz"] == pytest.approx(20.0, abs=1e-6)
    for key in ("jitter_mean_ms", "jitter_p99_ms", "jitter_max_ms", "period_std_ms"):
        assert pos[key] == pytest.approx(1.0, abs=1e-5), key
    vel = loops["velocity_loop"]
    assert vel["achieved_rate_hz"] == pytest.approx(50.0, abs=1e-6)
    assert vel["jitter_max_ms"] == pytest.approx(0.0, abs=1e-5)
    acc = loops["acceleration_loop"]
    assert acc["configured_rate_hz"] == 100.0
    assert acc["achieved_rate_hz"] == pytest.approx(1 / 0.0102, abs=1e-6)
    assert acc["jitter_p99_ms"] == pytest.approx(0.2, abs=1e-5)
    assert acc["period_mean_ms"] == pytest.approx(10.2, abs=1e-6)


def test_metrics_json_and_figures(
    cascade_bag: tuple[Path, Design], cascade_metrics: dict[str, Any]
) -> None:
    bag_dir, _ = cascade_bag
    on_disk = json.loads((bag_dir / "metrics.json").read_text())
    assert on_disk == cascade_metrics
    for name in FIGURE_NAMES:
        path = bag_dir / "figures" / name
        assert path.stat().st_size > 15_000, name
        pixels = matplotlib.image.imread(path)
        assert pixels.shape[0] > 300 and pixels.shape[1] > 600, name
        assert np.std(pixels[..., :3]) > 0.05, f"{name} looks blank"


def test_goal_path_replaces_queue(pid_bag: tuple[Path, Design]) -> None:
    metrics = compute_metrics(load_run(pid_bag[0]))
    cancelled, *goals = metrics["goals"]
    assert cancelled["cancelled"] and not cancelled["reached"]
    assert cancelled["final_error_m"] is None and cancelled["max_deviation_m"] is None
    assert [(g["x_m"], g["y_m"]) for g in goals] == list(syn.GOALS)
    assert all(g["reached"] for g in goals) and metrics["all_reached"]
    assert metrics["reached_count"] == 2 and metrics["goal_count"] == 3
    assert goals[1]["max_deviation_m"] == pytest.approx(0.04, abs=1e-12)


def test_compare_two_bags(
    cascade_bag: tuple[Path, Design], pid_bag: tuple[Path, Design], tmp_path: Path
) -> None:
    overlay = tmp_path / "overlay.png"
    table = compare([cascade_bag[0], pid_bag[0]], out=overlay)
    assert table.columns == ["cascade", "pid"]
    rows = dict(table.rows)
    assert rows["goals reached"] == ["2/2", "2/3"]
    assert rows["max cross-track deviation [m]"] == ["0.0300", "0.0500"]
    assert rows["final error goal 1 [m]"][1] == "-"  # the cancelled goal
    assert rows["time to finish [s]"][0] == "19.60"
    text = table.render()
    lines = text.splitlines()
    assert "cascade" in lines[0] and len({len(line) for line in lines}) == 1
    assert overlay.stat().st_size > 15_000
    assert not (pid_bag[0] / "overlay.png").exists()


def test_cli_analyze_and_compare(
    cascade_bag: tuple[Path, Design], pid_bag: tuple[Path, Design], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert cli.main(["analyze", str(pid_bag[0])]) == 0
    assert "2/3 goals reached" in capsys.readouterr().out
    assert (pid_bag[0] / "metrics.json").exists()
    out = tmp_path / "cmp.png"
    assert cli.main(["compare", str(cascade_bag[0]), str(pid_bag[0]), "--out", str(out)]) == 0
    assert "RMS cross-track deviation" in capsys.readouterr().out and out.exists()


@pytest.mark.parametrize("command", ["analyze", "compare", "recover"])
def test_cli_bad_input_exits_2(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main([command, str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err and "missing" in err
    (tmp_path / "not_a_bag").mkdir()
    assert cli.main([command, str(tmp_path / "not_a_bag")]) == 2


def test_console_script_reports_bad_input(tmp_path: Path) -> None:
    script = Path(sys.executable).with_name("omni-humanoid")
    result = subprocess.run([str(script), "analyze", str(tmp_path / "nope")],
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "does not exist" in result.stderr


def test_pure_helpers() -> None:
    assert cross_track(np.array([[3.0, 4.0]]), (0.0, 0.0), (0.0, 0.0)).tolist() == [5.0]
    stats = period_statistics(np.array([0.0]), 10.0)
    assert stats["samples"] == 1 and stats["achieved_rate_hz"] is None
    events = [GoalEvent(0.0, "point", ((1.0, 1.0),)), GoalEvent(1.0, "path", ()),
              GoalEvent(2.0, "reached", ((1.0, 1.0),), stamp_s=2.0)]
    (goal,) = goal_timeline(events)
    assert goal.cancelled and goal.reached_s is None  # an empty path cancels the queue


def test_analysis_needs_no_rclpy() -> None:
    """The bag tools run anywhere: importing them loads no ROS client library."""
    code = (
        "import sys\n"
        "import omni_humanoid_tools.analysis.report, omni_humanoid_tools.analysis.figures\n"
        "import omni_humanoid_tools.analysis.comparison, omni_humanoid_tools.bag.recovery\n"
        "import omni_humanoid_tools.harness.cli\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces')))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, check=True)
    assert result.stdout.strip() == "[]"


def test_a_complete_record_has_no_truth_gap(cascade_metrics: dict[str, Any]) -> None:
    assert cascade_metrics["truth_missing_samples"] == 0
    assert cascade_metrics["truth_longest_gap_s"] == pytest.approx(syn.DT_S, abs=1e-9)
    assert "WARNING" not in format_metrics(cascade_metrics)


def test_lost_ground_truth_is_counted_and_warned_about(tmp_path: Path) -> None:
    # A recorder on a machine loaded past its cores once lost 684 ms of every 250 Hz topic
    # in a lockstep run: a goal reached inside the gap got the truth of 0.4 s earlier as
    # its "final error" (34 mm instead of 3). The metrics say so.
    bag_dir = tmp_path / "lossy_run"
    write_synthetic_bag(bag_dir, controller="cascade", drop_truth_s=(5.0, 5.5))
    metrics = analyze(bag_dir)
    # stamps 5.01 .. 5.49 (49 samples at 10 ms) are gone: one interval of 0.5 s
    assert metrics["truth_missing_samples"] == 49
    assert metrics["truth_longest_gap_s"] == pytest.approx(0.5, abs=1e-9)
    assert "WARNING: 49 ground-truth samples are missing (the longest gap 0.500 s)" in (
        format_metrics(metrics))


def test_docs_list_every_metric_with_its_unit() -> None:
    """docs/recording.md's metrics.json table is the metric tables' own rendering."""
    docs = (Path(__file__).resolve().parents[1] / "docs" / "recording.md").read_text()
    assert metrics_markdown() in docs, "regenerate the table: print(metrics_markdown())"
