"""A Foxglove WebSocket client for the asv_live tests (the ``websockets`` package, sync API).

It speaks the protocol as the Foxglove app does: subprotocol ``foxglove.sdk.v1``; JSON text
frames from the server (``serverInfo``, ``advertise``, ``unadvertise``, ``status``); a
``subscribe`` request naming a subscription id and a channel id; binary ``messageData``
frames (opcode 0x01, uint32 subscription id, uint64 log time in ns, both little-endian, then
the message bytes).

The SDK's server (0.30.3) sends a channel's ``advertise`` before it registers the channel
for the client, so a ``subscribe`` sent at once can be answered with a status "Unknown
channel ID: N" (measured: 0-2 of 200 channels created while a client subscribed to each at
once); the client then subscribes again, as its subscription never took effect."""

from __future__ import annotations

import contextlib
import json
import re
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest
from websockets.sync.client import ClientConnection, connect

from asv_live.live_server import SUBPROTOCOL

MESSAGE_DATA = 0x01
_HEADER = struct.Struct("<BIQ")


@dataclass
class Received:
    topic: str
    log_time: int
    data: bytes


@dataclass
class FoxgloveClient:
    """One connection; ``pump(until, timeout)`` reads frames until ``until()`` holds."""

    ws: ClientConnection
    server_info: dict[str, Any] | None = None
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised
    subscriptions: dict[int, str] = field(default_factory=dict)  # subscription id -> topic
    received: list[Received] = field(default_factory=list)
    texts: list[dict[str, Any]] = field(default_factory=list)
    resubscribed: int = 0

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            self.texts.append(msg)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                for channel in msg["channels"]:
                    self.channels[channel["topic"]] = channel
            elif msg["op"] == "unadvertise":
                gone = set(msg["channelIds"])
                self.channels = {t: c for t, c in self.channels.items() if c["id"] not in gone}
            elif msg["op"] == "status":
                unknown = re.fullmatch(r"Unknown channel ID: (\d+)", msg.get("message", ""))
                if unknown is not None:
                    self._subscribe_again(int(unknown.group(1)))
            return
        opcode, subscription, log_time = _HEADER.unpack_from(frame, 0)
        if opcode == MESSAGE_DATA:
            topic = self.subscriptions[subscription]
            self.received.append(Received(topic, log_time, bytes(frame[_HEADER.size :])))

    def pump(self, until: Callable[[], bool], timeout: float, interval: float = 0.02) -> bool:
        """Read frames until ``until()`` is true (True) or ``timeout`` s passed (False); the
        condition is checked after every frame and every ``interval`` s without one (it may
        be the server's state, which no frame announces)."""
        deadline = time.monotonic() + timeout
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            try:
                frame = self.ws.recv(timeout=min(left, interval))
            except TimeoutError:
                continue
            self._handle(frame)
        return True

    def subscribe(self, topic: str) -> int:
        """Subscribe to the advertised ``topic``; the subscription id."""
        subscription = len(self.subscriptions) + 1
        self.subscriptions[subscription] = topic
        self._send_subscribe(subscription, self.channels[topic]["id"])
        return subscription

    def _send_subscribe(self, subscription: int, channel_id: int) -> None:
        request = {"id": subscription, "channelId": channel_id}
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [request]}))

    def _subscribe_again(self, channel_id: int) -> None:
        for subscription, topic in self.subscriptions.items():
            if self.channels.get(topic, {}).get("id") == channel_id:
                self.resubscribed += 1
                self._send_subscribe(subscription, channel_id)

    def messages(self, topic: str) -> list[Received]:
        return [r for r in self.received if r.topic == topic]


@pytest.fixture
def foxglove_client() -> Iterator[Callable[..., FoxgloveClient]]:
    """``foxglove_client(url) -> FoxgloveClient``, connected; closed after the test."""
    with contextlib.ExitStack() as stack:

        def open_client(url: str, timeout: float = 10.0) -> FoxgloveClient:
            ws = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=timeout)
            return FoxgloveClient(stack.enter_context(ws))

        yield open_client
