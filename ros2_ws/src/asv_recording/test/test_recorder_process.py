"""The recorder as a child process (python -m asv_recording.recorder_node): SIGKILL mid-episode
keeps the closed episodes intact and the open one's complete chunks; SIGTERM closes all."""

from __future__ import annotations

import json
import signal
import subprocess

from rclpy.duration import Duration
from rclpy.node import Node
from rosbags.highlevel import AnyReader

from asv_common.qos import reliable_qos
from asv_msgs.msg import LearningUpdate, PolicySensitivity, ThrusterCommand, VesselState
from asv_recording.bag_reader import BagReadError, read_episode, read_raw

TYPES = {
    "vessel_state": VesselState,
    "thruster_command": ThrusterCommand,
    "policy_sensitivity": PolicySensitivity,
    "learning_update": LearningUpdate,
}


def episode(ep: int, steps: int, done: bool = True) -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = []
    for k in range(steps + 1):
        state = VesselState(episode=ep, step=k, done=done and k == steps)
        state.eta = [float(k), float(ep), 0.5]
        out.append(("vessel_state", state))
        if k < steps:
            cmd = ThrusterCommand(episode=ep, step=k)
            cmd.force = [float(k), 1.0, 2.0]
            out.append(("thruster_command", cmd))
            sens = PolicySensitivity(episode=ep, step=k, rows=14, cols=5)
            sens.policy_sensitivity = [0.5 * k] * 70
            out.append(("policy_sensitivity", sens))
    return out


class Peer:
    def __init__(self, ctx, ros_process, tmp_path, wait_until) -> None:
        self.run_dir = tmp_path / "run"
        self.log = open(tmp_path / "recorder.log", "w")
        self.process = ros_process(
            "-m",
            "asv_recording.recorder_node",
            "--ros-args",
            "-p",
            f"run_dir:={self.run_dir}",
            "-p",
            "chunk_size:=1024",
            "-p",
            "grace_period:=0.2",
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        self.node = Node("peer", context=ctx)
        qos = reliable_qos(1000)
        self.pubs = {t: self.node.create_publisher(c, t, qos) for t, c in TYPES.items()}
        matched = wait_until(lambda: all(p.get_subscription_count() for p in self.pubs.values()))
        assert matched, self.output()
        # Our writers see the recorder's readers; its readers may not know our writers yet (a
        # sample sent before that is only repaired at Fast DDS's next heartbeat, 3 s): wait
        # until the recorder says each of its subscriptions matched a publisher.
        lines = [f"matched /{topic}: " for topic in TYPES]
        matched = wait_until(lambda: all(line in self.output() for line in lines), timeout=30.0)
        assert matched, self.output()

    def send(self, messages, acked: bool = False) -> None:
        """Publish; with ``acked``, return once the recorder's readers acknowledged all (this
        can take up to Fast DDS's heartbeat period of 3 s)."""
        for topic, msg in messages:
            self.pubs[topic].publish(msg)
        for pub in self.pubs.values() if acked else ():
            assert pub.wait_for_all_acked(Duration(seconds=10.0))

    def summary(self) -> dict:
        path = self.run_dir / "recording.json"
        return json.loads(path.read_text()) if path.exists() else {}

    def output(self) -> str:
        self.log.flush()
        with open(self.log.name) as f:
            return f.read()

    def close(self) -> None:
        self.node.destroy_node()
        self.log.close()


def by_topic(messages) -> dict[str, list]:
    out: dict[str, list] = {}
    for topic, msg in messages:
        out.setdefault(f"/{topic}", []).append(msg)
    return out


def on_disk(path) -> int:
    """Messages in the complete chunks of ``path`` (0 while it does not exist)."""
    try:
        return len(read_raw(path, allow_truncated=True).messages)
    except BagReadError:
        return 0


def rosbags_counts(path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with AnyReader([path]) as reader:
        for c, _, raw in reader.messages():
            reader.deserialize(raw, c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + 1
    return counts


def test_sigkill_mid_episode__closed_files_intact__open_file_complete_chunks(
    ros_context, ros_process, wait_until, tmp_path
):
    peer = Peer(ros_context, ros_process, tmp_path, wait_until)
    try:
        first, second = episode(1, 8), episode(2, 40, done=False)
        peer.send(first)
        closed = wait_until(lambda: peer.summary().get("episodes", {}).get("1", {}).get("closed"))
        assert closed, peer.output()
        peer.send(second)
        open_file = peer.run_dir / "episode_0002.mcap"
        assert wait_until(lambda: on_disk(open_file) >= 60, timeout=10.0), peer.output()
        peer.process.send_signal(signal.SIGKILL)
        assert peer.process.wait(timeout=10.0) == -signal.SIGKILL
    finally:
        peer.close()

    expected = {t: len(v) for t, v in by_topic(first).items()}
    assert rosbags_counts(peer.run_dir / "episode_0001.mcap") == expected
    assert peer.summary()["episodes"]["1"]["counts"] == expected
    try:
        read_raw(open_file)
        raise AssertionError("an unclosed file must not read as complete")
    except BagReadError as exc:
        assert "without a footer" in exc.problem
    recovered = read_episode(open_file, allow_truncated=True)
    sent = by_topic(second)
    assert sum(len(v) for v in recovered.values()) >= 60
    for topic, messages in recovered.items():
        assert [m for _, m in messages] == sent[topic][: len(messages)]  # a prefix, in order


def test_sigterm__drains_and_closes_every_file(ros_context, ros_process, wait_until, tmp_path):
    peer = Peer(ros_context, ros_process, tmp_path, wait_until)
    try:
        first, second = episode(1, 5), episode(2, 30, done=False)
        update = LearningUpdate(update_index=1, episodes=1, theta_after=[1.0, 2.0])
        peer.send(first + [("learning_update", update)] + second, acked=True)
        peer.process.send_signal(signal.SIGTERM)
        assert peer.process.wait(timeout=10.0) == 0, peer.output()
    finally:
        peer.close()

    for name, sent in (("episode_0001.mcap", first), ("episode_0002.mcap", second)):
        path = peer.run_dir / name
        assert read_raw(path).complete
        assert rosbags_counts(path) == {t: len(v) for t, v in by_topic(sent).items()}
    assert [m for _, m in read_episode(peer.run_dir / "learning.mcap")["/learning_update"]] == [
        update
    ]
    summary = peer.summary()
    assert summary["closed"] and summary["episodes"]["2"]["close_reason"] == "shutdown"
    assert summary["received"]["/policy_sensitivity"] == 5 + 30
