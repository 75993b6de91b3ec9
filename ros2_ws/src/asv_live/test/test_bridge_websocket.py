"""The live view end to end: the simulator as a process (``python -m asv_sim.simulator_node``),
the bridge in this process, a Foxglove WebSocket client. The client subscribes to
``/vessel_state`` and receives the vessel's poses during an episode started with the
simulator's ``reset_episode`` service; decoded with ``rclpy.serialization``, they are the
states the simulator published (episode, step, eta), as a peer that answers every state with
a thruster command received them. A second test runs the bridge as a process: its start line
with the URL, a clean stop on SIGTERM, and exit status 1 naming a port already in use."""

from __future__ import annotations

import math
import queue
import re
import signal
import subprocess
import threading
import time

import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from asv_common.qos import reliable_qos
from asv_common.repeats import RepeatFilter
from asv_live.bridge_config import DEFAULT_TOPICS, DEFAULT_WORKER_TOPICS
from asv_live.bridge_node import FoxgloveBridgeNode
from asv_live.live_server import LiveServer
from asv_msgs.msg import ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode
from asv_recording.msg_definitions import full_definition

STEP_CAP = 25
TOPIC_COUNT = len(DEFAULT_TOPICS) + len(DEFAULT_WORKER_TOPICS)  # the single stack's
CRUISE_F, CRUISE_A = [0.0, 50.0, 50.0], [math.pi / 2, 0.0, 0.0]


class Peer(Node):
    """Answers every state with a constant command (the controller's part, without the MPC);
    records the states it received (an exact repeat once) and calls reset_episode."""

    def __init__(self, context) -> None:
        super().__init__("peer", context=context)
        self.repeats = RepeatFilter()
        self.states: list[VesselState] = []
        self.lock = threading.Lock()
        self.pub = self.create_publisher(ThrusterCommand, "thruster_command", reliable_qos(100))
        self.sub = self.create_subscription(
            VesselState, "vessel_state", self._on_state, reliable_qos(100)
        )
        self.reset_client = self.create_client(ResetEpisode, "reset_episode")

    def _on_state(self, msg: VesselState) -> None:
        if self.repeats.is_repeat("state", msg.episode, msg.step, msg):
            return
        with self.lock:
            self.states.append(msg)
        if not msg.done:
            self.pub.publish(
                ThrusterCommand(
                    episode=msg.episode, step=msg.step, force=CRUISE_F, azimuth=CRUISE_A
                )
            )

    def done(self) -> bool:
        with self.lock:
            return bool(self.states) and self.states[-1].done


def reset(peer: Peer, wait_until, seed: int, attempts: int = 3) -> ResetEpisode.Response:
    """Across processes a service response can be lost while the client's reader matches
    (ros2/rmw_fastrtps#390): retried, as the simulator's own tests do."""
    request = ResetEpisode.Request(use_default_initial_state=True, seed=seed)
    for _ in range(attempts):
        future = peer.reset_client.call_async(request)
        if wait_until(future.done, timeout=10.0):
            return future.result()
        peer.reset_client.remove_pending_request(future)
    raise AssertionError("no reset_episode response")


def key(state: VesselState) -> tuple[int, int, tuple[float, ...]]:
    return state.episode, state.step, tuple(state.eta)


def test_websocket_client_receives_the_vessel_poses_of_an_episode(
    ros_context, spin, wait_until, ros_process, tmp_path, foxglove_client
):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": STEP_CAP}))
    sim = ros_process(
        "-m", "asv_sim.simulator_node", "--ros-args", "-p", f"scenario_file:={scenario}"
    )
    bridge = FoxgloveBridgeNode(
        context=ros_context,
        parameter_overrides=[Parameter("port", value=0), Parameter("discovery_period", value=0.1)],
    )
    peer = Peer(ros_context)
    spin(bridge, peer)
    client = foxglove_client(bridge.url)
    # the bridge advertises /vessel_state once the simulator's publisher is in the graph
    assert client.pump(lambda: "/vessel_state" in client.channels, timeout=60.0), (
        f"not advertised; simulator exit {sim.poll()}, channels {sorted(client.channels)}"
    )
    channel = client.channels["/vessel_state"]
    assert (channel["schemaName"], channel["encoding"]) == ("asv_msgs/msg/VesselState", "cdr")
    assert channel["schema"] == full_definition("asv_msgs/msg/VesselState")
    client.subscribe("/vessel_state")
    sub = bridge.subscriptions_by_topic["/vessel_state"]
    assert client.pump(lambda: bridge.server.subscribed("/vessel_state") == 1, timeout=10.0)
    assert wait_until(
        lambda: (
            sub.get_publisher_count() == 1
            and peer.sub.get_publisher_count() == 1
            and peer.pub.get_subscription_count() >= 1
            and peer.reset_client.service_is_ready()
        ),
        timeout=30.0,
    )
    response = reset(peer, wait_until, seed=7)
    assert response.success, response.message
    assert wait_until(peer.done, timeout=60.0), f"peer got {len(peer.states)} states"

    def received_done() -> bool:
        return any(
            deserialize_message(r.data, VesselState).done for r in client.messages("/vessel_state")
        )

    assert client.pump(received_done, timeout=30.0)
    filt = RepeatFilter()
    over_ws = []
    for r in client.messages("/vessel_state"):
        state = deserialize_message(r.data, VesselState)
        if not filt.is_repeat("state", state.episode, state.step, state):
            over_ws.append(state)
    with peer.lock:
        published = list(peer.states)
    assert [key(s) for s in over_ws] == [key(s) for s in published]
    assert {s.episode for s in over_ws} == {response.episode}
    assert [s.step for s in over_ws] == list(range(len(over_ws)))
    assert over_ws[-1].done and len(over_ws) == STEP_CAP + 1  # the step cap ends it
    assert key(over_ws[0]) == key(response.initial_state)
    moved = math.dist(over_ws[0].eta[:2], over_ws[-1].eta[:2])
    assert moved > 0.1, f"the vessel did not move: {over_ws[0].eta} -> {over_ws[-1].eta}"
    times = [r.log_time for r in client.messages("/vessel_state")]
    assert times == sorted(times) and abs(times[-1] - time.time_ns()) < 60e9  # receive times


def read_lines(process: subprocess.Popen) -> queue.Queue[str]:
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        for line in process.stdout:
            lines.put(line)

    threading.Thread(target=pump, daemon=True).start()
    return lines


def wait_line(lines: queue.Queue[str], pattern: str, timeout: float) -> re.Match[str]:
    deadline, seen = time.monotonic() + timeout, []
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
        except queue.Empty:
            break
        seen.append(line)
        match = re.search(pattern, line)
        if match:
            return match
    raise AssertionError(f"no line matching {pattern!r} within {timeout} s:\n{''.join(seen)}")


def test_bridge_process__start_line_stop_on_sigterm_port_in_use(ros_process):
    bridge = ros_process(
        "-m",
        "asv_live.bridge_node",
        "--ros-args",
        "-p",
        "port:=0",
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    lines = read_lines(bridge)
    up = wait_line(
        lines,
        r"\[asv_foxglove_bridge\]: bridge up on ws://127\.0\.0\.1:(\d+), "
        f"{TOPIC_COUNT} topics of workers "
        r"\['/'\]",
        timeout=60.0,
    )
    port = int(up.group(1))
    taken = ros_process(
        "-m",
        "asv_live.bridge_node",
        "--ros-args",
        "-p",
        f"port:={port}",
        "-r",
        "__node:=second_bridge",
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    out, _ = taken.communicate(timeout=60.0)
    assert taken.returncode == 1, out
    assert f"cannot serve ws://127.0.0.1:{port}: " in out and "in use" in out
    bridge.send_signal(signal.SIGTERM)
    wait_line(
        lines, rf"bridge stopped: forwarded 0 messages on 0 of {TOPIC_COUNT} topics", timeout=30.0
    )
    assert bridge.wait(timeout=30.0) == 0
    free = LiveServer("127.0.0.1", port)  # the port is free again
    assert free.port == port
    free.stop()
