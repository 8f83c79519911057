"""The security posture of docs/security.md: discovery stays on the machine in every run,
and the package's one network server listens on loopback only.

The listener test starts ``foxglove_bridge`` as ``run --foxglove`` does (the shipped
parameter files, the harness's environment) and reads the kernel's socket tables
(``/proc/net/tcp``, ``tcp6``) for the sockets the process holds.
"""

from __future__ import annotations

import ast
import ipaddress
import os
import re
import socket
import struct
import time
from pathlib import Path

import pytest

from omni_humanoid_tools.config import FoxgloveBridgeConfig
from omni_humanoid_tools.harness import run
from omni_humanoid_tools.harness.processes import ProcessGroup
from omni_humanoid_tools.harness.run import BRIDGE, fresh_domain_id, node_environment
from omni_humanoid_tools.harness.stack import params_files_for
from omni_humanoid_tools.live_view import is_loopback

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("omni_humanoid_core", "omni_humanoid_ros", "omni_humanoid_control",
            "omni_humanoid_sim", "omni_humanoid_tools")
#: Calls that open a listening socket: the socket module, the standard servers, asyncio,
#: websockets and foxglove-sdk.
LISTENER_CALLS = re.compile(
    r"^(socket\.(socket|create_server)|.*\.bind|.*\.listen|(http\.server|socketserver)\..*"
    r"|.*HTTPServer|.*TCPServer|.*UDPServer|asyncio\.start_(unix_)?server|.*create_server"
    r"|.*\.serve|foxglove\.start_server|start_server)$")
#: The modules allowed to open one, each covered by a test below.
LISTENERS = {"omni_humanoid_tools/foxglove_bridge_node.py": "foxglove.start_server"}
LISTEN = "0A"  # TCP_LISTEN in /proc/net/tcp


def test_node_environment_keeps_discovery_on_the_machine(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A user's wider range, static peers or the old switch do not reach a run's nodes."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    monkeypatch.setenv("ROS_STATIC_PEERS", "192.168.0.1;remote.example")
    monkeypatch.setenv("ROS_LOCALHOST_ONLY", "0")
    monkeypatch.setenv("ROS_DOMAIN_ID", "3")
    env = node_environment(42)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "42"
    assert "ROS_STATIC_PEERS" not in env and "ROS_LOCALHOST_ONLY" not in env
    assert env["PATH"] == os.environ["PATH"]  # the rest is the user's
    run.keep_own_discovery_local()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_STATIC_PEERS" not in os.environ and "ROS_LOCALHOST_ONLY" not in os.environ


def test_every_node_process_takes_the_harness_environment() -> None:
    """Each module that starts node processes gives them node_environment's environment."""
    starters = []
    for path in sorted((REPO / "omni_humanoid_tools").rglob("*.py")):
        text = path.read_text()
        if "ProcessGroup(" in text and path.name != "processes.py":
            starters.append(path.name)
            assert re.search(r"^\s*env = node_environment\(", text, re.MULTILINE), path
            assert all(m == "ProcessGroup(env," for m in
                       re.findall(r"ProcessGroup\(\w*,", text)), path
    assert starters == ["bench.py", "run.py"]


def _calls(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Call):
            names.add(ast.unparse(node.func))
    return names


def test_the_bridge_is_the_only_listener_of_the_package() -> None:
    """A new server anywhere in the package fails here until it has a test of its own."""
    found: dict[str, set[str]] = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            hits = {c for c in _calls(path) if LISTENER_CALLS.match(c)}
            if hits:
                found[str(path.relative_to(REPO))] = hits
    assert found == {module: {call} for module, call in LISTENERS.items()}


def test_the_bridge_binds_loopback_by_default() -> None:
    assert FoxgloveBridgeConfig().host == "127.0.0.1"
    shipped = (REPO / "config" / "foxglove_bridge.yaml").read_text()
    host = re.search(r"^\s+host:\s*(\S+)\s*$", shipped, re.MULTILINE)
    assert host is not None and is_loopback(host[1])


def _address(hex_address: str) -> tuple[str, int]:
    """An address of /proc/net/tcp(6): host bytes in network order, 32-bit words native."""
    host, port = hex_address.split(":")
    raw = bytes.fromhex(host)
    words = struct.unpack(f"={len(raw) // 4}I", raw)
    packed = struct.pack(f"!{len(words)}I", *words)
    return str(ipaddress.ip_address(packed)), int(port, 16)


def _sockets_of(pid: int) -> set[str]:
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    return inodes


def tcp_listeners(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every listening TCP socket of process ``pid``."""
    inodes = _sockets_of(pid)
    found = []
    for table in ("tcp", "tcp6"):
        for row in Path(f"/proc/net/{table}").read_text().splitlines()[1:]:
            fields = row.split()
            if fields[3] == LISTEN and fields[9] in inodes:
                found.append(_address(fields[1]))
    return found


def test_proc_net_addresses_are_decoded() -> None:
    """The decoding against a socket of this process."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        assert ("127.0.0.1", server.getsockname()[1]) in tcp_listeners(os.getpid())


@pytest.mark.integration
def test_the_bridge_listens_on_loopback_only(tmp_path: Path) -> None:
    """Started as ``run --foxglove 0`` starts it: one TCP listener, on 127.0.0.1."""
    group = ProcessGroup(node_environment(fresh_domain_id()), tmp_path)
    group.start(BRIDGE, params_files_for(BRIDGE, {"port": 0}, tmp_path))
    log = tmp_path / f"{BRIDGE}.log"
    try:
        deadline = time.monotonic() + 60.0
        port = None
        while port is None and time.monotonic() < deadline:
            assert not group.dead(), log.read_text()
            match = re.search(r"foxglove bridge on ws://([^:]+):(\d+)",
                              log.read_text() if log.exists() else "")
            port = int(match[2]) if match else None
            time.sleep(0.2)
        assert port is not None, log.read_text()
        assert tcp_listeners(group.procs[BRIDGE].pid) == [("127.0.0.1", port)]
    finally:
        group.stop([BRIDGE])
        group.close_logs()
