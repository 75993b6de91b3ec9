"""Replay of recorded files over DDS: fast (in-process and the CLI) and timed."""

from __future__ import annotations

import subprocess
import threading
import time

import pytest
from rclpy.node import Node
from rclpy.serialization import serialize_message

from asv_bringup import replay
from asv_bringup.replay import Replayer, select_topics
from asv_common.qos import reliable_qos
from asv_msgs.msg import PolicySensitivity, ThrusterCommand, VesselState
from asv_recording.bag_reader import read_raw
from asv_recording.mcap_episode_writer import McapEpisodeWriter

TOPICS = {
    "/vessel_state": "asv_msgs/msg/VesselState",
    "/thruster_command": "asv_msgs/msg/ThrusterCommand",
    "/policy_sensitivity": "asv_msgs/msg/PolicySensitivity",
}
TYPES = {"/vessel_state": VesselState, "/thruster_command": ThrusterCommand}
TYPES["/policy_sensitivity"] = PolicySensitivity


def recorded(path, steps: int, dt_ns: int = 10_000_000) -> dict[str, list]:
    """Write an episode file (log times ``dt_ns`` apart); returns the messages per topic."""
    sent: dict[str, list] = {t: [] for t in TOPICS}
    writer = McapEpisodeWriter(path, TOPICS, chunk_size=4096)
    for k in range(steps):
        s = VesselState(episode=3, step=k, done=k == steps - 1)
        s.eta = [float(k), 2.0, -1.0]
        c = ThrusterCommand(episode=3, step=k)
        c.force = [0.0, 5.0 * k, 1.0]
        p = PolicySensitivity(episode=3, step=k, solver_message=f"ok {k}", theta=[0.5] * 14)
        for i, (topic, msg) in enumerate(
            (("/vessel_state", s), ("/thruster_command", c), ("/policy_sensitivity", p))
        ):
            writer.write(topic, serialize_message(msg), k * dt_ns + i)
            sent[topic].append(msg)
    writer.close()
    return sent


class Listener(Node):
    def __init__(self, ctx) -> None:
        super().__init__("listener", context=ctx)
        self.got: dict[str, list] = {t: [] for t in TOPICS}
        self.lock = threading.Lock()
        for topic, cls in TYPES.items():
            self.create_subscription(cls, topic, self._cb(topic), reliable_qos(1000))

    def _cb(self, topic):
        def cb(msg) -> None:
            with self.lock:
                self.got[topic].append(msg)

        return cb

    def count(self) -> int:
        with self.lock:
            return sum(len(v) for v in self.got.values())


def test_replay__fast__same_messages_in_order(ros_context, spin, wait_until, tmp_path):
    sent = recorded(tmp_path / "episode_0003.mcap", 60)
    listener = Listener(ros_context)
    node = Node("replayer", context=ros_context)
    spin(listener)
    replayer = Replayer(node, read_raw(tmp_path / "episode_0003.mcap"))
    assert replayer.wait_for_subscribers(10.0)
    counts = replayer.play()
    assert counts == {t: 60 for t in TOPICS}
    assert wait_until(lambda: listener.count() == 180, timeout=10.0)
    assert listener.got == sent
    node.destroy_node()


def test_replay__timed__follows_recorded_times_scaled(ros_context, spin, wait_until, tmp_path):
    recorded(tmp_path / "e.mcap", 11, dt_ns=100_000_000)  # 1.0 s of recording
    listener = Listener(ros_context)
    node = Node("replayer", context=ros_context)
    spin(listener)
    episode = select_topics(read_raw(tmp_path / "e.mcap"), ["vessel_state"])
    replayer = Replayer(node, episode)
    assert list(replayer.publishers) == ["/vessel_state"]
    assert replayer.wait_for_subscribers(10.0)
    stamps: list[float] = []
    publisher = replayer.publishers["/vessel_state"]
    publish = publisher.publish
    publisher.publish = lambda data: (stamps.append(time.monotonic()), publish(data))
    assert replayer.play(rate=4.0) == {"/vessel_state": 11}
    assert stamps[-1] - stamps[0] == pytest.approx(0.25, abs=0.1)  # 1.0 s recorded, at 4x
    assert all(t >= stamps[0] + 0.025 * i - 0.002 for i, t in enumerate(stamps))  # never early
    assert wait_until(lambda: listener.count() == 11)
    assert [m.step for m in listener.got["/vessel_state"]] == list(range(11))
    with pytest.raises(ValueError, match="rate"):
        replayer.play(rate=0.0)
    node.destroy_node()


def test_replay_cli__fast_topic_selection(ros_context, spin, wait_until, ros_process, tmp_path):
    sent = recorded(tmp_path / "episode_0003.mcap", 25)
    listener = Listener(ros_context)
    spin(listener)
    args = [str(tmp_path / "episode_0003.mcap"), "--fast", "--topics", "thruster_command"]
    process = ros_process(
        "-m", "asv_bringup.replay", *args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    out, err = process.communicate(timeout=30.0)
    assert process.returncode == 0, err
    assert "replayed 25 messages" in out and "/thruster_command 25" in out
    assert wait_until(lambda: listener.count() == 25)
    assert listener.got["/thruster_command"] == sent["/thruster_command"]
    assert listener.got["/vessel_state"] == []


def test_replay_cli__damaged_file__message_and_exit_1(tmp_path, capsys):
    path = tmp_path / "episode_0003.mcap"
    recorded(path, 40)
    data = path.read_bytes()
    bad = tmp_path / "damaged.mcap"
    bad.write_bytes(data[: len(data) // 2])
    assert replay.main([str(bad), "--fast"]) == 1
    err = capsys.readouterr().err
    assert f"replay: error: {bad}: incomplete" in err and "Traceback" not in err
    assert replay.main([str(tmp_path / "nope.mcap")]) == 1
    assert "cannot read" in capsys.readouterr().err
