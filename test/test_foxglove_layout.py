"""The shipped Foxglove layout (config/foxglove/omni_humanoid_layout.json): valid JSON, a
tree of the panels it configures, only topics and fields that exist, the URDF the bridge
serves, the frames of both trees, the signals of Figs 10-13 and a diagnostics panel."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from omni_humanoid_core import frames
from omni_humanoid_ros import topics
from omni_humanoid_tools.live_view import URDF_URI

REPO = Path(__file__).resolve().parents[1]
LAYOUT = REPO / "config" / "foxglove" / "omni_humanoid_layout.json"
KNOWN = {t.name: t for t in topics.KNOWN_TOPICS}


@pytest.fixture(scope="module")
def layout() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(LAYOUT.read_text(encoding="utf-8"))
    return data


def leaves(node: Any) -> Iterator[str]:
    if isinstance(node, str):
        yield node
    else:
        yield from leaves(node["first"])
        yield from leaves(node["second"])


def message_paths(config: dict[str, Any]) -> list[str]:
    paths = [p["value"] for p in config.get("paths", [])]
    if "xAxisPath" in config:
        paths.append(config["xAxisPath"]["value"])
    return paths


def field_exists(type_name: str, fields: list[str]) -> bool:
    """Whether ``a.b.c`` is a field chain of the ROS message type (rclpy's classes)."""
    msg: Any = topics.message_class(type_name)()
    for name in fields:
        if name not in msg.get_fields_and_field_types():
            return False
        msg = getattr(msg, name)
    return isinstance(msg, float | int)


def test_every_panel_is_placed_once_and_configured(layout: dict[str, Any]) -> None:
    placed = list(leaves(layout["layout"]))
    assert sorted(placed) == sorted(layout["configById"])


def test_plot_paths_name_existing_topics_and_numeric_fields(layout: dict[str, Any]) -> None:
    plots = {k: v for k, v in layout["configById"].items() if k.startswith("Plot!")}
    assert len(plots) == 4
    for key, config in plots.items():
        paths = message_paths(config)
        assert paths, key
        for path in paths:
            match = re.fullmatch(r"(/[a-z_/]+)\.([a-z_.]+)", path)
            assert match, path
            topic, fields = match.group(1), match.group(2).split(".")
            assert topic in KNOWN, f"{key}: unknown topic {topic}"
            assert field_exists(KNOWN[topic].type, fields), f"{key}: no field {path}"


def test_plots_carry_the_figures_signals(layout: dict[str, Any]) -> None:
    """The topics of omni_humanoid_tools/analysis/figures.py's Figs 10-13."""
    configs = layout["configById"]
    truth = topics.GROUND_TRUTH.name
    path = configs["Plot!fig10_path"]
    assert path["xAxisVal"] == "custom"
    assert path["xAxisPath"]["value"] == f"{truth}.pose.pose.position.x"
    assert f"{truth}.pose.pose.position.y" in message_paths(path)
    assert {f"{truth}.pose.pose.position.{a}" for a in "xy"} <= set(
        message_paths(configs["Plot!fig11_displacement"]))
    assert {f"{topics.VELOCITY_REF.name}.twist.linear.{a}" for a in "xy"} <= set(
        message_paths(configs["Plot!fig12_velocity"]))
    assert {f"{topics.ACCEL_REF.name}.accel.linear.{a}" for a in "xy"} <= set(
        message_paths(configs["Plot!fig13_acceleration"]))


def test_3d_panel_draws_the_served_urdf_and_both_trees(layout: dict[str, Any]) -> None:
    panel = layout["configById"]["3D!robot"]
    urdf = [layer for layer in panel["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    assert [layer["url"] for layer in urdf] == [URDF_URI]
    assert (REPO / URDF_URI.removeprefix("package://omni_humanoid/")).is_file()
    assert panel["followTf"] == frames.BASE_LINK
    shown = {k.removeprefix("frame:") for k, v in panel["transforms"].items() if v["visible"]}
    assert shown == {frames.BASE_LINK, frames.TRUTH_PREFIX + frames.BASE_LINK}
    assert set(panel["topics"]) <= set(KNOWN)


def test_diagnostics_panel_reads_diagnostics(layout: dict[str, Any]) -> None:
    panels = [v for k, v in layout["configById"].items() if k.startswith("DiagnosticSummary!")]
    assert [p["topicToRender"] for p in panels] == [topics.DIAGNOSTICS.name]
