"""A minimal Foxglove websocket client for the tests (subprotocol ``foxglove.sdk.v1``).

It reads the server's ``serverInfo`` and ``advertise``, subscribes to channels by topic,
collects their binary message frames (opcode 1) and fetches assets (opcode 4), as the
Foxglove app does; only what test_foxglove_bridge.py checks.
"""

from __future__ import annotations

import asyncio
import json
import struct
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

import websockets

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
FETCH_ASSET_RESPONSE = 0x04


@dataclass
class Session:
    """What a connection received."""

    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)
    messages: dict[str, list[bytes]] = field(default_factory=lambda: defaultdict(list))
    assets: dict[int, tuple[int, str, bytes]] = field(default_factory=dict)


async def connect(url: str, timeout_s: float) -> Any:
    """Connect, retrying while the server is not up yet, until ``timeout_s``."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        try:
            return await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
        except OSError:
            if loop.time() > deadline:
                raise
            await asyncio.sleep(0.2)


async def collect(url: str, topics: list[str], done: Any, *, timeout_s: float,
                  asset_uris: tuple[str, ...] = ()) -> Session:
    """Subscribe to ``topics`` and collect until ``done(session)``, ``timeout_s``, or the
    server closes the connection (the run ended)."""
    session = Session()
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    ws = await connect(url, timeout_s)
    subscribed: dict[int, str] = {}
    try:
        for request_id, uri in enumerate(asset_uris, start=1):
            await ws.send(json.dumps({"op": "fetchAsset", "uri": uri, "requestId": request_id}))
        while loop.time() < deadline and not done(session):
            try:
                frame = await asyncio.wait_for(ws.recv(), max(0.05, deadline - loop.time()))
            except (TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(frame, str):
                data = json.loads(frame)
                if data["op"] == "serverInfo":
                    session.server_info = data
                elif data["op"] == "advertise":
                    new = []
                    for channel in data["channels"]:
                        session.channels[channel["topic"]] = channel
                        if channel["topic"] in topics:
                            sub_id = len(subscribed) + 1
                            subscribed[sub_id] = channel["topic"]
                            new.append({"id": sub_id, "channelId": channel["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                continue
            opcode = frame[0]
            if opcode == MESSAGE_DATA:
                sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                session.messages[subscribed[sub_id]].append(bytes(frame[13:]))
            elif opcode == FETCH_ASSET_RESPONSE:
                request_id, status, length = struct.unpack_from("<IBI", frame, 1)
                error = frame[10:10 + length].decode()
                session.assets[request_id] = (status, error, bytes(frame[10 + length:]))
    finally:
        await ws.close()
    return session
