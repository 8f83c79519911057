"""The foxglove_bridge's pure parts: channel schemas, the assets it serves, the bind check."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from omni_humanoid_core.param_schema import ParameterError
from omni_humanoid_ros import topics
from omni_humanoid_tools.bag.message_definitions import full_text
from omni_humanoid_tools.config import FoxgloveBridgeConfig
from omni_humanoid_tools.live_view import (
    URDF_URI,
    AssetServer,
    channel_schema,
    exposure_warning,
    is_loopback,
)

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("topic", [*topics.ALL_TOPICS, topics.TF, topics.TF_STATIC],
                         ids=lambda t: t.name)
def test_every_topic_has_a_cdr_channel_with_its_full_definition(topic: topics.Topic) -> None:
    schema = channel_schema(topic)
    assert (schema.message_encoding, schema.encoding, schema.name) == (
        "cdr", "ros2msg", topic.type)
    assert schema.data.decode() == full_text(topic.type)


def test_odometry_schema_holds_its_dependencies() -> None:
    text = channel_schema(topics.ODOM).data.decode()
    deps = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert deps[:2] == ["MSG: geometry_msgs/PoseWithCovariance", "MSG: geometry_msgs/Pose"]
    assert "MSG: std_msgs/Header" in deps


def test_the_urdf_is_served_byte_for_byte() -> None:
    server = AssetServer(REPO)
    assert server(URDF_URI) == (REPO / "urdf" / "omni_humanoid.urdf").read_bytes()
    assert (server.fetched, server.refused) == (1, 0)


@pytest.mark.parametrize("uri", [
    "package://omni_humanoid/config/robot.yaml",        # another folder
    "package://omni_humanoid/urdf/../setup.py",          # an escape
    "package://omni_humanoid/urdf/missing.urdf",         # no such file
    "package://other_pkg/urdf/omni_humanoid.urdf",       # another package
    "file:///etc/passwd",                                # another scheme
])
def test_nothing_else_of_the_disk_is_served(uri: str) -> None:
    server = AssetServer(REPO)
    assert server(uri) is None
    assert (server.fetched, server.refused) == (0, 1)


def test_loopback_addresses() -> None:
    assert [is_loopback(h) for h in ("127.0.0.1", "127.0.1.1", "::1", "localhost")] == [
        True] * 4
    assert [is_loopback(h) for h in ("0.0.0.0", "::", "192.168.1.5", "example.org")] == [
        False] * 4


def test_binding_another_interface_warns_what_it_exposes() -> None:
    assert exposure_warning("127.0.0.1", 8765) is None
    warning = exposure_warning("0.0.0.0", 8765)
    assert warning is not None
    assert "0.0.0.0:8765" in warning and "without authentication" in warning


def test_bridge_defaults_bind_loopback_and_an_empty_host_is_refused() -> None:
    config = FoxgloveBridgeConfig()
    assert (config.host, config.port) == ("127.0.0.1", 8765)
    with pytest.raises(ParameterError, match="parameter 'host'"):
        FoxgloveBridgeConfig(host=" ")


def test_run_refuses_a_bad_foxglove_port() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "omni_humanoid_tools.harness.cli", "run",
         str(REPO / "config" / "scenarios" / "four_points.yaml"), "--foxglove", "70000"],
        capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert "--foxglove port must be in [0, 65535], got 70000" in proc.stderr
