"""The odometry check's route generator and arithmetic, on synthetic data (no physics)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from omni_humanoid_core.odometry_correction import OdometryCorrection
from omni_humanoid_sim.calibrate import Move
from omni_humanoid_sim.odometry_moves import (
    ROUTE_LENGTH_M,
    ROUTE_SEGMENTS,
    Route,
    RouteRun,
    Track,
    random_routes,
)
from omni_humanoid_sim.odometry_results import (
    direction_result,
    route_result,
    summarise,
    summarise_routes,
    summarise_speed,
    track_result,
)
from omni_humanoid_tools.harness.cli import main


def _move(true_xy: tuple[float, float], odometry_xy: tuple[float, float],
          corrected_xy: tuple[float, float]) -> Move:
    return Move(odometry_xy_m=np.array(odometry_xy), odometry_yaw_rad=0.0,
                corrected_xy_m=np.array(corrected_xy), true_xy_m=np.array(true_xy),
                true_yaw_rad=0.0)


def test_random_routes_are_seeded_and_within_bounds() -> None:
    routes = random_routes(20, seed=3)
    assert routes == random_routes(20, seed=3)
    assert random_routes(5, seed=3) == routes[:5]  # drawn in order
    assert random_routes(5, seed=4) != routes[:5]
    counts = {len(r.lengths_m) for r in routes}
    assert counts <= set(range(ROUTE_SEGMENTS[0], ROUTE_SEGMENTS[1] + 1))
    assert len(counts) > 1
    for route in routes:
        assert len(route.directions_rad) == len(route.lengths_m)
        assert -math.pi <= route.start_yaw_rad < math.pi
        assert all(0.0 <= d < 2.0 * math.pi for d in route.directions_rad)
        assert all(ROUTE_LENGTH_M[0] <= x <= ROUTE_LENGTH_M[1] for x in route.lengths_m)
    with pytest.raises(ValueError, match="count"):
        random_routes(-1, seed=0)


def test_direction_residuals_of_a_synthetic_move() -> None:
    # The plant went 0.3 % further than the gains-only odometry and 0.1 deg to its left;
    # the table (a uniform 1.001 at +0.1 deg) leaves 0.2 % of scale and no rotation.
    truth = 0.75 * 1.003 * np.exp(1j * math.radians(30.1))
    odometry = 0.75 * np.exp(1j * math.radians(30.0))
    corrected = 0.75 * 1.001 * np.exp(1j * math.radians(30.1))
    move = _move((truth.real, truth.imag), (odometry.real, odometry.imag),
                 (corrected.real, corrected.imag))
    table = OdometryCorrection.from_table([0.0, math.pi], [1.001, 1.001],
                                          [math.radians(0.1)] * 2)
    result = direction_result(30.0, move, table)
    assert result["distance_m"] == pytest.approx(0.75 * 1.003, abs=1e-6)
    assert result["gains_only"]["scale_error_pct"] == pytest.approx(0.3, abs=1e-6)
    assert result["gains_only"]["rotation_deg"] == pytest.approx(0.1, abs=1e-6)
    # |1.003 e^(0.1 deg) - 1| / 1.003
    expected = abs(1.003 * np.exp(1j * math.radians(0.1)) - 1.0) / 1.003
    assert result["gains_only"]["error_pct"] == pytest.approx(100.0 * expected, abs=1e-6)
    assert result["with_table"]["scale_error_pct"] == pytest.approx(100.0 * (1.003 / 1.001 - 1.0),
                                                                    abs=1e-6)
    assert result["with_table"]["rotation_deg"] == pytest.approx(0.0, abs=1e-6)
    assert result["table"] == {"scale": 1.001, "rotation_deg": pytest.approx(0.1)}
    assert result["measured_minus_table"]["scale_pct"] == pytest.approx(0.2, abs=1e-6)
    assert result["measured_minus_table"]["rotation_deg"] == pytest.approx(0.0, abs=1e-6)

    summary = summarise([result, result], [result])
    assert summary["rows"]["with_table"]["scale_error_pct"]["worst"] == pytest.approx(
        result["with_table"]["scale_error_pct"])
    assert summary["rows"]["worse_with_table"] == []
    assert summary["mid_rows_measured_minus_interpolated"]["scale_pct"]["median"] == (
        pytest.approx(0.2, abs=1e-6))


def test_the_speed_summary_sets_the_diagonals_apart() -> None:
    def row(direction: float, error_pct: float) -> dict[str, object]:
        residual = {"error_pct": error_pct, "scale_error_pct": 0.0, "rotation_deg": 0.0}
        return {"direction_deg": direction, "gains_only": residual, "with_table": residual}

    rows = [row(d, 0.5 if d % 90.0 == 45.0 else 0.01) for d in np.arange(0.0, 360.0, 15.0)]
    summary = summarise_speed(rows)
    assert summary["diagonals"]["with_table"]["error_pct"]["median"] == pytest.approx(0.5)
    assert summary["rows"]["with_table"]["error_pct"]["median"] == pytest.approx(0.01)
    assert summary["rows"]["with_table"]["error_pct"]["worst"] == pytest.approx(0.5)


def test_route_errors_of_a_synthetic_run() -> None:
    # Two segments: 3 m along x, then 4 m along y; the odometry ends 7 mm (gains only)
    # and 2 mm (table) off, and strayed furthest at 10 mm and 3 mm.
    route = Route(0.5, (0.0, math.pi / 2.0), (3.0, 4.0))
    corners = (_move((3.0, 0.0), (3.005, 0.0), (3.001, 0.0)),
               _move((3.0, 4.0), (3.007, 4.0), (3.0, 4.002)))
    result = route_result(route, RouteRun(corners, 0.010, 0.003))
    assert result["distance_m"] == pytest.approx(7.0)
    assert result["segments_deg_m"] == [[0.0, 3.0], [90.0, 4.0]]
    assert result["gains_only"]["final_error_mm"] == pytest.approx(7.0)
    assert result["gains_only"]["final_error_pct"] == pytest.approx(0.1)
    assert result["gains_only"]["max_error_mm"] == pytest.approx(10.0)
    assert result["with_table"]["final_error_mm"] == pytest.approx(2.0)
    assert result["with_table"]["max_error_pct"] == pytest.approx(100.0 * 0.003 / 7.0, abs=1e-6)
    # a one-segment route that the table makes worse: 1 mm without it, 9 mm with it
    worse = route_result(Route(0.0, (0.0,), (3.0,)),
                         RouteRun((_move((3.0, 0.0), (3.001, 0.0), (3.009, 0.0)),), 0.001, 0.009))
    summary = summarise_routes([result, worse])
    assert summary["worse_with_table"] == [1]
    assert summary["gains_only"]["final_error_mm"]["worst"] == pytest.approx(7.0)


def test_a_tracks_rotation_and_what_no_table_holds() -> None:
    # The odometry drifts 2 mm a metre to the left of the truth (the truth turned
    # clockwise by atan(0.002)) and wanders 3 mm about that line, once a metre.
    d = np.linspace(0.05, 2.0, 40)
    wander = 0.003 * np.sin(2.0 * math.pi * d)
    gains_only = 0.002 * d + wander
    with_table = wander  # a table that holds the drift leaves the wander
    phased = 0.002 * d  # a model that holds the wander leaves the drift
    result = track_result(45.0, Track(d, gains_only, with_table, phased))
    assert result["distance_m"] == pytest.approx(2.0)
    slope = float(d @ gains_only / (d @ d))  # the wander tilts the fitted line a little
    assert result["gains_only"]["rotation_deg"] == pytest.approx(
        math.degrees(math.atan(-slope)), abs=1e-6)
    assert result["gains_only"]["rotation_deg"] == pytest.approx(
        -math.degrees(0.002), abs=0.02)
    assert result["gains_only"]["off_line_mm"] == pytest.approx(
        1e3 * np.max(np.abs(gains_only - slope * d)), abs=1e-3)
    assert 2.5 < result["with_table"]["off_line_mm"] < 3.5  # about the wander's amplitude
    assert result["with_table"]["final_mm"] == pytest.approx(1e3 * wander[-1], abs=1e-3)
    assert result["gains_only"]["max_mm"] == pytest.approx(1e3 * gains_only.max(), abs=1e-3)
    assert result["with_table"]["min_mm"] == pytest.approx(1e3 * wander.min(), abs=1e-3)
    assert result["roller_phase"]["off_line_mm"] == pytest.approx(0.0, abs=1e-6)
    assert result["roller_phase"]["rotation_deg"] == pytest.approx(-math.degrees(
        math.atan(0.002)), abs=1e-6)
    assert result["samples"][0] == [0.05, pytest.approx(1e3 * gains_only[0], abs=1e-3),
                                    pytest.approx(1e3 * wander[0], abs=1e-3),
                                    pytest.approx(1e3 * phased[0], abs=1e-3)]
    assert len(result["samples"]) == 40
    with pytest.raises(ValueError, match="increasing"):
        track_result(0.0, Track(d[::-1], gains_only, with_table, phased))


def test_the_tracks_figure_draws_every_track(tmp_path: Path) -> None:
    from matplotlib.image import imread

    from omni_humanoid_tools.analysis.figures import odometry_tracks_figure

    d = np.linspace(0.05, 1.0, 20)
    tracks = [track_result(direction, Track(d, k * 0.001 * d, np.zeros_like(d), -0.001 * d))
              for k, direction in enumerate((0.0, 45.0))]
    path = odometry_tracks_figure(tracks, tmp_path / "sub" / "tracks.png")
    height, width = imread(path).shape[:2]
    assert (width, height) == (900, 540)  # 7.5 x 4.5 in at 120 dpi


def test_cli_rejects_a_bad_job_count(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "odometry", "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
