"""The Foxglove WebSocket server of the bridge (Foxglove SDK, ``foxglove-sdk``). ROS-free.

One SDK ``Context`` per server, so two bridges in one process (tests) keep their channels
apart. ``advertise`` creates a channel (``asv_live.topics.ChannelSpec``): the SDK announces it
to every connected client (``advertise``) and sends a logged message to the clients that
subscribed to it (a binary ``messageData`` frame: opcode 1, subscription id, log time, the
CDR bytes). The protocol has no latching: a client that subscribes after a latched topic's
message was logged would never see it (the scenario's obstacles, sent once per episode).
So the server keeps the last ``keep`` messages of each latched channel, and when a client
subscribes to one, ``send_kept`` sends them again. They go to every subscriber of the
channel: the SDK can log to one sink (``sink_id``), but its Python API does not tell which
sink a client is (``Client.id`` is another counter; measured with 0.30.3: client 1 was sink
4 after three MCAP sinks). A repeat of a latched topic's messages, ending with its newest,
changes nothing a panel shows. The SDK calls ``on_subscribe`` on a thread of its own, after
it subscribed the client's sink; the callback only queues the request and calls ``wake``
(the node triggers a guard condition), so the kept messages go out from the thread that
logs, in order with the live ones (never an older one after a newer one).
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass

import foxglove
from foxglove.websocket import ChannelView, Client, ServerListener

from asv_live.bridge_config import ws_url
from asv_live.topics import ChannelSpec

SUBPROTOCOL = "foxglove.sdk.v1"  # what the SDK's server accepts (foxglove.websocket.v1: HTTP 400)


class LiveServerError(Exception):
    """The server cannot start (e.g. the port is in use)."""


@dataclass
class _Channel:
    channel: foxglove.Channel
    kept: deque[tuple[bytes, int]] | None  # latched: the last messages and their log times


class LiveServer(ServerListener):
    """A running Foxglove WebSocket server; ``stop()`` ends it (idempotent)."""

    def __init__(
        self,
        host: str,
        port: int,
        *,
        name: str = "asv",
        keep: int = 100,
        wake: Callable[[], None] | None = None,
    ) -> None:
        self.keep = keep
        self.wake = wake
        self.context = foxglove.Context()
        self._channels: dict[str, _Channel] = {}
        self._by_id: dict[int, str] = {}  # SDK channel id -> topic
        self._requests: deque[int] = deque()  # channels subscribed to, not yet served
        self._lock = threading.Lock()  # the subscriber counts (SDK threads and the caller's)
        self.subscribers: Counter[str] = Counter()  # topic -> subscribed clients
        self.logged: Counter[str] = Counter()  # topic -> messages logged
        try:
            self._server: foxglove.WebSocketServer | None = foxglove.start_server(
                name=name, host=host, port=port, context=self.context, server_listener=self
            )
        except RuntimeError as exc:  # the SDK's FoxgloveError (bind failed, bad address)
            raise LiveServerError(f"cannot serve {ws_url(host, port)}: {exc}") from None
        self.host = host
        self.port = self._server.port  # the bound one (port 0: the one the OS gave)

    @property
    def url(self) -> str:
        return ws_url(self.host, self.port)

    @property
    def topics(self) -> list[str]:
        """The advertised topics, in the order they were advertised."""
        return list(self._channels)

    def advertise(self, spec: ChannelSpec, latched: bool = False) -> None:
        """Create the channel of ``spec.topic`` (once; a second call changes nothing)."""
        if spec.topic in self._channels:
            return
        schema = foxglove.Schema(
            name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema.encode()
        )
        channel = foxglove.Channel(
            spec.topic,
            schema=schema,
            message_encoding=spec.message_encoding,
            context=self.context,
        )
        kept = deque(maxlen=self.keep) if latched else None
        self._channels[spec.topic] = _Channel(channel, kept)
        self._by_id[channel.id()] = spec.topic

    def log(self, topic: str, data: bytes, log_time: int) -> None:
        """Send one message (CDR bytes, log time in ns) to the clients subscribed to ``topic``."""
        entry = self._channels[topic]
        entry.channel.log(data, log_time=log_time)
        self.logged[topic] += 1
        if entry.kept is not None:
            entry.kept.append((data, log_time))

    def send_kept(self) -> int:
        """Send the kept messages of every latched channel a client subscribed to since the
        last call (once per channel, to its subscribers); the number of messages sent."""
        requested: set[int] = set()
        while self._requests:
            requested.add(self._requests.popleft())
        sent = 0
        for channel_id in sorted(requested):
            topic = self._by_id.get(channel_id)
            entry = self._channels.get(topic) if topic is not None else None
            if entry is None or entry.kept is None:
                continue
            for data, log_time in list(entry.kept):
                entry.channel.log(data, log_time=log_time)
                sent += 1
        return sent

    # --- ServerListener (called on the SDK's threads) -----------------------------------
    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        with self._lock:
            self.subscribers[channel.topic] += 1
        self._requests.append(channel.id)
        if self.wake is not None:
            self.wake()

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        with self._lock:
            self.subscribers[channel.topic] -= 1

    def subscribed(self, topic: str) -> int:
        """Clients subscribed to ``topic`` now."""
        with self._lock:
            return self.subscribers[topic]

    def stop(self) -> None:
        """Stop the server and close the channels (idempotent)."""
        server, self._server = self._server, None
        if server is None:
            return
        server.stop()
        for entry in self._channels.values():
            entry.channel.close()


__all__ = ["SUBPROTOCOL", "LiveServer", "LiveServerError"]
