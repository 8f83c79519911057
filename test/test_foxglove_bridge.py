"""The live view: `omni-humanoid run --foxglove PORT` serves the run to a Foxglove client.

One lockstep run of the golden cascade route with the bridge beside it (a fresh domain,
127.0.0.1): a websocket client offering ``foxglove.sdk.v1`` receives the advertised
channels, decodes messages of /odom, /observer/odom, /wheel_cmd and /diagnostics with
rclpy's deserializer, the frame transforms of both trees and of every moving joint of the
URDF (wheels, rollers, trunk, arms) on /tf and the fixed frames on /tf_static, and
fetches the URDF asset; the run's metrics are then the golden file's,
bit for bit: the bridge does not touch the control chain.
"""

from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
from foxglove_client import Session, collect
from rclpy.serialization import deserialize_message

from omni_humanoid_core.joint_frames import JointFrames
from omni_humanoid_ros import cdr, topics
from omni_humanoid_tools.harness import golden
from omni_humanoid_tools.harness.run import fresh_domain_id
from omni_humanoid_tools.live_view import URDF_URI

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "omni_humanoid_tools.harness.cli"]
#: Messages of each decoded topic the client must receive.
N_MESSAGES = 5
DECODED = (topics.ODOM, topics.OBSERVER_ODOM, topics.WHEEL_CMD, topics.DIAGNOSTICS)
WATCHED = [t.name for t in DECODED] + [topics.TF.name, topics.TF_STATIC.name]
REFUSED_URI = "package://omni_humanoid/config/robot.yaml"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def tf_children(session: Session) -> dict[str, set[str]]:
    """Child frames seen on /tf, by parent frame."""
    children: dict[str, set[str]] = {}
    for data in session.messages[topics.TF.name]:
        for t in cdr.decode_tf_message(data):
            children.setdefault(t.frame_id, set()).add(t.child_frame_id)
    return children


def complete(session: Session) -> bool:
    children = tf_children(session)
    return (all(len(session.messages[t.name]) >= N_MESSAGES for t in DECODED)
            and bool(session.messages[topics.TF_STATIC.name]) and len(session.assets) == 2
            and "odom" in children and "world" in children and "wheel_fl_link" in children)


@pytest.fixture(scope="module")
def live_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The golden cascade route in lockstep with ``--foxglove PORT``, and what a client got."""
    tmp = tmp_path_factory.mktemp("foxglove")
    scenario = golden.write_variant(REPO, "cascade", tmp)
    port = free_port()
    out = tmp / "runs"
    proc = subprocess.Popen([*CLI, "run", str(scenario), *golden.LOCKSTEP_FLAGS,
                             "--foxglove", str(port), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        session = asyncio.run(collect(f"ws://127.0.0.1:{port}", WATCHED, complete,
                                      timeout_s=60.0, asset_uris=(URDF_URI, REFUSED_URI)))
        output, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    runs = sorted(p for p in out.iterdir() if (p / "metrics.json").is_file())
    assert runs, f"no metrics.json (exit {proc.returncode})\n{output[-3000:]}"
    return {"session": session, "code": proc.returncode, "output": output,
            "dir": runs[-1], "metrics": json.loads((runs[-1] / "metrics.json").read_text())}


def test_client_gets_the_advertised_channels_as_cdr(live_run: dict[str, Any]) -> None:
    session: Session = live_run["session"]
    assert session.server_info["capabilities"] == ["time", "assets"]
    expected = {t.name for t in topics.ALL_TOPICS} | {topics.TF.name, topics.TF_STATIC.name}
    assert set(session.channels) == expected
    for topic in (*topics.ALL_TOPICS, topics.TF, topics.TF_STATIC):
        channel = session.channels[topic.name]
        assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
        assert channel["schemaName"] == topic.type
    assert "MSG: geometry_msgs/TransformStamped" in session.channels["/tf"]["schema"]


def test_messages_decode_with_rclpy(live_run: dict[str, Any]) -> None:
    session: Session = live_run["session"]
    for topic in DECODED:
        received = session.messages[topic.name]
        assert len(received) >= N_MESSAGES, topic.name
        cls = topics.message_class(topic.type)
        decoded = [deserialize_message(data, cls) for data in received[:N_MESSAGES]]
        if topic in (topics.ODOM, topics.OBSERVER_ODOM):
            child = "base_footprint" if topic == topics.ODOM else "base_link"
            assert all(m.header.frame_id == "odom" for m in decoded)
            assert all(m.child_frame_id == child for m in decoded)
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in decoded]
            assert stamps == sorted(stamps)
        elif topic == topics.WHEEL_CMD:
            assert all(len(m.velocity) == 4 for m in decoded)
        else:
            names = {s.name for m in decoded for s in m.status}
            assert names, "a /diagnostics message without status"


def test_both_frame_trees_and_the_fixed_frames(live_run: dict[str, Any]) -> None:
    session: Session = live_run["session"]
    children = tf_children(session)
    assert children["odom"] == {"base_footprint"}
    assert children["base_footprint"] == {"base_link"}
    # The moving joints, from /joint_states: every one of the URDF's, the wheels too.
    for joint in JointFrames.from_urdf((REPO / "urdf" / "omni_humanoid.urdf").read_text()).joints:
        assert joint.child in children.get(joint.parent, set()), joint.name
    assert {"wheel_fl_link", "wheel_rl_link", "wheel_rr_link", "wheel_fr_link",
            "trunk_link"} <= children["base_link"]
    assert children["world"] == {"ground_truth/base_footprint"}
    assert children["ground_truth/base_footprint"] == {"ground_truth/base_link"}
    static = cdr.decode_tf_message(session.messages[topics.TF_STATIC.name][0])
    pairs = {(t.frame_id, t.child_frame_id) for t in static}
    assert ("world", "odom") in pairs and ("base_link", "imu_link") in pairs
    world_odom = next(t for t in static if t.child_frame_id == "odom")
    assert world_odom.translation == (0.0, 0.0, 0.0)  # the harness starts both at one pose


def test_urdf_asset_is_served_and_parses(live_run: dict[str, Any]) -> None:
    session: Session = live_run["session"]
    status, error, data = session.assets[1]
    assert (status, error) == (0, "")
    assert data == (REPO / "urdf" / "omni_humanoid.urdf").read_bytes()
    robot = ET.fromstring(data)
    links = {link.get("name") for link in robot.iter("link")}
    assert robot.tag == "robot" and {"base_link", "imu_link", "trunk_link"} <= links
    refused_status, refused_error, _ = session.assets[2]
    assert refused_status == 1 and refused_error


def test_lockstep_metrics_with_the_bridge_are_golden(live_run: dict[str, Any]) -> None:
    assert live_run["code"] == 0, live_run["output"][-3000:]
    assert "foxglove port" in live_run["output"]
    expected = golden.load_golden(REPO)["cascade"]
    found = golden.differences(expected, golden.route_metrics(live_run["metrics"],
                                                                   live_run["dir"]), "cascade")
    assert not found, "moved from the golden file:\n" + "\n".join(found[:40])
    log = (live_run["dir"] / "logs" / "foxglove_bridge.log").read_text()
    assert "foxglove bridge on ws://127.0.0.1:" in log


def test_a_taken_port_is_one_line_and_exit_2() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        proc = subprocess.run(
            [sys.executable, "-m", "omni_humanoid_tools.foxglove_bridge_node", "--ros-args",
             "-p", f"port:={port}"], env=env, capture_output=True, text=True, timeout=60,
            check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith(
        f"error: parameters 'host'/'port': cannot serve on 127.0.0.1:{port}: ")

