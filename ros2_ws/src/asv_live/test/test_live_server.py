"""The bridge's Foxglove server (SDK) against a WebSocket client: the protocol, one channel per
topic with its ros2msg schema, the CDR bytes and log time as logged, latched channels' kept
messages for a client that subscribes later, a port in use."""

from __future__ import annotations

import threading
import time

import pytest
from websockets.exceptions import ConnectionClosed, InvalidMessage, InvalidStatus
from websockets.sync.client import connect

from asv_live.live_server import SUBPROTOCOL, LiveServer, LiveServerError
from asv_live.topics import channel_spec

STATE = "asv_msgs/msg/VesselState"


@pytest.fixture
def server():
    woken = threading.Event()
    live = LiveServer("127.0.0.1", 0, name="test", keep=2, wake=woken.set)
    live.woken = woken
    yield live
    live.stop()


def test_protocol__server_info_advertise_subscribe_message_data(server, foxglove_client):
    assert server.port > 0 and server.url == f"ws://127.0.0.1:{server.port}"
    spec = channel_spec("/vessel_state", STATE)
    server.advertise(spec)
    server.advertise(spec)  # once only
    client = foxglove_client(server.url)
    assert client.ws.subprotocol == SUBPROTOCOL == "foxglove.sdk.v1"
    assert client.pump(lambda: "/vessel_state" in client.channels, timeout=10.0)
    assert client.server_info["name"] == "test"
    channel = client.channels["/vessel_state"]
    assert channel["encoding"] == "cdr"
    assert (channel["schemaName"], channel["schemaEncoding"]) == (STATE, "ros2msg")
    assert channel["schema"] == spec.schema
    assert [t for t in client.texts if t["op"] == "advertise"] == [
        {"op": "advertise", "channels": [channel]}
    ]
    client.subscribe("/vessel_state")
    assert client.pump(lambda: server.subscribed("/vessel_state") == 1, timeout=10.0)
    payload = b"\x00\x01\x00\x00" + bytes(range(40))
    server.log("/vessel_state", payload, 1_700_000_000_123_456_789)
    assert client.pump(lambda: len(client.received) == 1, timeout=10.0)
    (got,) = client.received
    assert (got.topic, got.log_time, got.data) == (
        "/vessel_state",
        1_700_000_000_123_456_789,
        payload,
    )
    assert server.logged["/vessel_state"] == 1


def test_latched__a_later_client_gets_the_kept_messages_in_order(server, foxglove_client):
    server.advertise(channel_spec("/scenario_markers", "visualization_msgs/msg/MarkerArray"), True)
    server.advertise(channel_spec("/odom", "nav_msgs/msg/Odometry"))
    for i in range(3):  # keep = 2: the last two are kept
        server.log("/scenario_markers", bytes([i]), 100 + i)
    server.log("/odom", b"gone", 200)  # not latched: nothing kept
    client = foxglove_client(server.url)
    assert client.pump(lambda: {"/scenario_markers", "/odom"} <= set(client.channels), 10.0)
    client.subscribe("/odom")
    client.subscribe("/scenario_markers")
    assert server.woken.wait(timeout=10.0)  # on_subscribe asked for the kept messages
    assert client.pump(lambda: server.subscribed("/scenario_markers") == 1, timeout=10.0)
    assert server.send_kept() == 2
    assert server.send_kept() == 0  # served once
    server.log("/odom", b"live", 300)  # one client queue: it arrives after anything sent before
    assert client.pump(lambda: client.messages("/odom"), timeout=10.0)
    assert [(r.topic, r.log_time, r.data) for r in client.received] == [
        ("/scenario_markers", 101, b"\x01"),
        ("/scenario_markers", 102, b"\x02"),
        ("/odom", 300, b"live"),  # and not the /odom message logged before: not latched
    ]


def test_kept_messages__again_to_every_subscriber_ending_with_the_newest(server, foxglove_client):
    """The SDK's Python API cannot log to one client (its id is no sink id): a later client's
    subscription sends the kept messages to the earlier subscribers too."""
    server.advertise(channel_spec("/reference_path", "nav_msgs/msg/Path"), latched=True)
    server.log("/reference_path", b"path", 5)
    first = foxglove_client(server.url)
    assert first.pump(lambda: "/reference_path" in first.channels, timeout=10.0)
    first.subscribe("/reference_path")
    assert first.pump(lambda: server.subscribed("/reference_path") == 1, timeout=10.0)
    assert server.send_kept() == 1
    assert first.pump(lambda: len(first.received) == 1, timeout=10.0)
    server.log("/reference_path", b"newer", 6)
    second = foxglove_client(server.url)
    assert second.pump(lambda: "/reference_path" in second.channels, timeout=10.0)
    second.subscribe("/reference_path")
    assert second.pump(lambda: server.subscribed("/reference_path") == 2, timeout=10.0)
    assert server.send_kept() == 2
    assert second.pump(lambda: len(second.received) == 2, timeout=10.0)
    assert first.pump(lambda: len(first.received) == 4, timeout=10.0)
    assert [(r.log_time, r.data) for r in second.received] == [(5, b"path"), (6, b"newer")]
    assert [r.data for r in first.received] == [b"path", b"newer", b"path", b"newer"]


def test_the_v1_websocket_subprotocol_is_refused(server):
    """What the installed SDK accepts: foxglove.sdk.v1 only (HTTP 400 otherwise)."""
    with pytest.raises(InvalidStatus, match="400"):
        connect(server.url, subprotocols=["foxglove.websocket.v1"], open_timeout=10.0)


def test_port_in_use__error_names_the_url(server):
    with pytest.raises(
        LiveServerError, match=rf"cannot serve ws://127.0.0.1:{server.port}: .*in use"
    ):
        LiveServer("127.0.0.1", server.port)


def test_stop__idempotent_and_refuses_new_connections(server):
    """No WebSocket session opens after stop. The SDK closes its listener on its own runtime: a
    connection accepted in that moment is dropped before the handshake (ConnectionClosed or
    InvalidMessage: 10 of 300 stops under a CPU hog, one failed CI); the port must then refuse
    connections (OSError) within 10 s."""
    url = server.url
    server.stop()
    server.stop()
    deadline = time.monotonic() + 10.0
    dropped = 0
    while True:
        try:
            opened = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5.0)
        except OSError:
            break  # refused: the listener is gone
        except (ConnectionClosed, InvalidMessage):
            dropped += 1  # accepted while stopping, closed before any handshake
        else:
            opened.close()
            pytest.fail(f"a WebSocket session opened on {url} after stop()")
        assert time.monotonic() < deadline, f"{url} still accepts after 10 s ({dropped} dropped)"
        time.sleep(0.05)
