"""Recorder node in-process over DDS: two synthetic episodes of all four types, decoded by the
independent rosbags reader; parameters; CDR episode parsing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader

from asv_common import names
from asv_common.qos import reliable_qos
from asv_msgs.msg import LearningUpdate, PolicySensitivity, ThrusterCommand, VesselState
from asv_recording.bag_reader import read_raw
from asv_recording.recorder_node import RecorderNode, header_episode_step

TYPES = {
    "vessel_state": VesselState,
    "thruster_command": ThrusterCommand,
    "policy_sensitivity": PolicySensitivity,
    "learning_update": LearningUpdate,
}


def episode_messages(episode: int, steps: int) -> list[tuple[str, object]]:
    """A synthetic lockstep episode: states 0..steps (the last done), commands and sensitivities
    0..steps-1, with distinct values, empty and non-empty sequences and strings."""
    out: list[tuple[str, object]] = []
    for k in range(steps + 1):
        s = VesselState(episode=episode, step=k, stage_cost=0.25 * k + episode, mode=k % 2)
        s.header.stamp.sec, s.header.stamp.nanosec = 100 * episode + k, 500 * k
        s.header.frame_id = "ned"
        s.eta, s.nu = [k + 0.5, -1.5 * k, 0.01 * k], [0.1 * episode, 0.0, -0.2]
        s.done = s.terminated = k == steps
        s.applied_force, s.applied_azimuth = [1.0, 2.0, 3.0 * k], [1.57, 0.1, -0.1]
        out.append(("vessel_state", s))
        if k == steps:
            break
        c = ThrusterCommand(episode=episode, step=k, source=k % 3)
        c.header.frame_id = "b" * (k % 5)  # every CDR alignment case of the header
        c.force, c.azimuth = [10.0 + k, 20.0, -30.0], [1.5, 0.25 * k, -0.25]
        out.append(("thruster_command", c))
        p = PolicySensitivity(episode=episode, step=k, rows=2, cols=3, theta_version=episode)
        p.header.frame_id = "mpc"
        p.action_coordinates = "cartesian"
        p.policy_action = [float(k), 1.0, 2.0]
        p.applied_action = [] if k % 2 else [float(-k), 0.5, 0.25]
        p.policy_sensitivity = [0.1 * i * k for i in range(6)]
        p.sensitivity_valid = k % 4 != 3
        p.theta = [1.0, 2.0, float(episode)]
        p.solver_message = "Solve_Succeeded"
        p.iterations, p.solve_time = 7 + k, 0.002 * k
        out.append(("policy_sensitivity", p))
    return out


def learning_update(index: int) -> LearningUpdate:
    u = LearningUpdate(update_index=index, episodes=2, j_estimate=12.5, learning_rate=1e-3)
    u.episode_costs, u.gradient = [10.0, 15.0], [0.5, -0.25, 0.0]
    u.theta_before, u.theta_after = [1.0, 2.0, 3.0], [1.1, 1.9, 3.0]
    return u


def assert_same(ros_msg, bag_msg, where: str = "") -> None:
    """Every field of the rclpy message equals the rosbags-decoded one."""
    for name in ros_msg.get_fields_and_field_types():
        a, b = getattr(ros_msg, name), getattr(bag_msg, name)
        if hasattr(a, "get_fields_and_field_types"):
            assert_same(a, b, f"{where}{name}.")
        elif isinstance(a, str | bool | int | float):
            assert a == b, f"{where}{name}: {a!r} != {b!r}"
        else:
            assert np.asarray(a).tolist() == np.asarray(b).tolist(), f"{where}{name}"


def rosbags_messages(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for c in reader.connections:
            out.setdefault(c.topic, [])
        for c, _, raw in reader.messages():
            out[c.topic].append(reader.deserialize(raw, c.msgtype))
    return out


def test_recorder__two_episodes__rosbags_decodes_every_message(
    ros_context, spin, wait_until, tmp_path
):
    run_dir = tmp_path / "run"
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("run_dir", value=str(run_dir)),
            Parameter("grace_period", value=0.3),
            Parameter("chunk_size", value=2048),
        ],
    )
    peer = Node("peer", context=ros_context)
    pubs = {t: peer.create_publisher(cls, t, reliable_qos(1000)) for t, cls in TYPES.items()}
    spin(recorder, peer)
    assert wait_until(lambda: all(p.get_subscription_count() == 1 for p in pubs.values()))
    sent = episode_messages(1, 6) + [("learning_update", learning_update(1))]
    sent += episode_messages(2, 9)
    for topic, msg in sent:
        pubs[topic].publish(msg)

    def closed() -> bool:
        eps = recorder.stats["episodes"]
        return len(eps) == 2 and all(e["closed"] for e in eps.values())

    assert wait_until(closed, timeout=10.0)
    stats = recorder.stats
    assert stats["episodes"]["1"]["close_reason"] == "done"
    pubs["thruster_command"].publish(ThrusterCommand(episode=1, step=99))  # after its close
    assert wait_until(lambda: recorder.stats["late_written_apart"] == {"/thruster_command": 1})
    recorder.close()

    files = sorted(p.name for p in run_dir.iterdir())
    assert files == [
        "episode_0001.mcap",
        "episode_0002.mcap",
        "late_episode_0001.mcap",  # the message after episode 1's close, kept apart
        "learning.mcap",
        "recording.json",
    ]
    late = rosbags_messages(run_dir / "late_episode_0001.mcap")
    assert [(m.episode, m.step) for m in late["/thruster_command"]] == [(1, 99)]
    summary = json.loads((run_dir / "recording.json").read_text())
    for episode, name in ((1, "episode_0001.mcap"), (2, "episode_0002.mcap")):
        expected = [(f"/{t}", m) for t, m in sent if getattr(m, "episode", None) == episode]
        got = rosbags_messages(run_dir / name)
        assert set(got) == {"/vessel_state", "/thruster_command", "/policy_sensitivity"}
        counts = {t: len(v) for t, v in got.items()}
        assert counts == {t: sum(1 for tt, _ in expected if tt == t) for t in got}
        assert summary["episodes"][str(episode)]["counts"] == counts
        for topic in got:
            mine = [m for t, m in expected if t == topic]
            for ros_msg, bag_msg in zip(mine, got[topic], strict=True):
                assert_same(ros_msg, bag_msg, f"{name} {topic} ")
    learning = rosbags_messages(run_dir / "learning.mcap")
    assert list(learning) == ["/learning_update"] and len(learning["/learning_update"]) == 1
    assert_same(learning_update(1), learning["/learning_update"][0])
    assert summary["learning"]["counts"] == {"/learning_update": 1}
    assert summary["late_written_apart"] == {"/thruster_command": 1}
    assert summary["lost_in_middleware"] == {} and summary["errors"] == {}
    assert summary["episodes"]["2"]["step_gaps"] == {}
    raw = read_raw(run_dir / "episode_0002.mcap")
    assert raw.complete and raw.metadata["asv_recording"]["close_reason"] == "done"


def test_recorder__drain__takes_what_was_delivered_before_shutdown(
    ros_context, wait_until, tmp_path
):
    recorder = RecorderNode(
        context=ros_context, parameter_overrides=[Parameter("run_dir", value=str(tmp_path))]
    )
    peer = Node("peer", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    try:
        pub = peer.create_publisher(VesselState, "vessel_state", reliable_qos(1000))
        assert wait_until(lambda: pub.get_subscription_count() == 1)
        for k in range(50):
            pub.publish(VesselState(episode=1, step=k))
        assert pub.wait_for_all_acked(Duration(seconds=5.0))
        assert recorder.stats["received"] == {}  # delivered, not taken: nothing spun yet
        recorder.drain(executor)
        assert recorder.stats["received"] == {"/vessel_state": 50}
    finally:
        executor.shutdown()
        recorder.destroy_node()
        peer.destroy_node()
    assert read_raw(tmp_path / "episode_0001.mcap").counts()["/vessel_state"] == 50


def test_recorder__parameters__declared_and_validated(ros_context, tmp_path):
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[Parameter("run_dir", value=str(tmp_path / "r-%Y"))],
    )
    try:
        assert recorder.run_dir.name.startswith("r-2") and recorder.run_dir.is_dir()
        assert recorder.get_parameter("topics").value == list(TYPES)
        bad = recorder.set_parameters([Parameter("grace_period", value=-1.0)])[0]
        assert not bad.successful
        assert recorder.set_parameters([Parameter("grace_period", value=0.5)])[0].successful
        assert recorder.recorder.grace_period == 0.5
        read_only = recorder.set_parameters([Parameter("chunk_size", value=4096)])[0]
        assert not read_only.successful
    finally:
        recorder.destroy_node()


def test_recorder__mismatched_types__rejected(ros_context, tmp_path):
    from asv_common.config_io import ConfigError

    with pytest.raises(ConfigError, match="types"):
        RecorderNode(
            context=ros_context,
            parameter_overrides=[
                Parameter("run_dir", value=str(tmp_path)),
                Parameter("topics", value=["a", "b"]),
                Parameter("types", value=["asv_msgs/msg/VesselState"]),
            ],
        )


@pytest.mark.parametrize("record_view", [True, False])
def test_recorder__view_topics__subscribed_per_worker_latched_ones_transient_local(
    ros_context, tmp_path, record_view
):
    from rclpy.qos import DurabilityPolicy

    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("run_dir", value=str(tmp_path)),
            Parameter("record_view_topics", value=record_view),
            Parameter("workers", value=["/worker_0", "/worker_1"]),
        ],
    )
    try:
        view = {name for name, stream in recorder._streams.items() if stream.view}
        expected = {f"/worker_{i}/{t}" for i in (0, 1) for t in names.STANDARD_TOPICS}
        assert view == (expected if record_view else set())
        durability = {sub.topic_name: sub.qos_profile.durability for sub in recorder.subscriptions}
        for name in view:
            latched = name.rsplit("/", 1)[-1] in names.LATCHED_STANDARD_TOPICS
            assert (durability[name] == DurabilityPolicy.TRANSIENT_LOCAL) == latched, name
    finally:
        recorder.destroy_node()


@pytest.mark.parametrize("frame_id", ["", "a", "ab", "abc", "abcd", "abcde"])
def test_header_episode_step__matches_deserialization(frame_id):
    msg = ThrusterCommand(episode=123456, step=4242)
    msg.header.frame_id = frame_id
    data = serialize_message(msg)
    assert header_episode_step(data) == (123456, 4242)
    assert deserialize_message(data, ThrusterCommand).episode == 123456


def test_recorder__same_message__compares_content_not_padding(ros_context, tmp_path):
    """Two wire copies of one message may differ in their CDR padding bytes: still the same
    message (an exact repeat), while another content is not."""
    recorder = RecorderNode(
        context=ros_context, parameter_overrides=[Parameter("run_dir", value=str(tmp_path))]
    )
    try:
        cmd = ThrusterCommand(episode=3, step=7)
        cmd.header.frame_id = "body"  # 4 + 5 bytes: 3 padding bytes before the episode id
        cmd.force = [1.0, 2.0, 3.0]
        data = serialize_message(cmd)
        padded = bytearray(data)
        padded[4 + 12 + 5] = 0xFF  # encapsulation, stamp + string length, "body\0"
        assert bytes(padded) != data and header_episode_step(bytes(padded)) == (3, 7)
        assert recorder._same_message("/thruster_command", data, bytes(padded))
        other = ThrusterCommand(episode=3, step=7)
        other.header.frame_id, other.force = "body", [1.0, 2.0, 3.5]
        assert not recorder._same_message("/thruster_command", data, serialize_message(other))
    finally:
        recorder.destroy_node()


def test_recorder__tf_tf_static_and_diagnostics__in_the_episode_and_learning_files(
    ros_context, spin, wait_until, tmp_path
):
    """What a worker's simulator publishes for the ROS tools (its ``tf`` every state, the
    latched ``tf_static``) goes into that worker's episode file, every node's ``/diagnostics``
    into every open episode file and ``learning.mcap``: rosbags decodes all of them."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    run_dir = tmp_path / "run"
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("run_dir", value=str(run_dir)),
            Parameter("grace_period", value=0.2),
            Parameter("workers", value=["/worker_0"]),
            Parameter("discover_workers", value=False),
        ],
    )
    peer = Node("peer", context=ros_context, namespace="/worker_0")
    state = peer.create_publisher(VesselState, names.VESSEL_STATE, reliable_qos(1000))
    tf = peer.create_publisher(TFMessage, names.TF, reliable_qos(100))
    static = peer.create_publisher(TFMessage, names.TF_STATIC, reliable_qos(1, latched=True))
    diagnostics = peer.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)

    def transform(parent: str, child: str, x: float) -> TransformStamped:
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.transform.translation.x, t.transform.rotation.w = x, 1.0
        return t

    static.publish(TFMessage(transforms=[transform("map", "odom", 0.0)]))
    spin(recorder, peer)
    assert wait_until(
        lambda: all(p.get_subscription_count() == 1 for p in (state, tf, diagnostics, static))
    )
    health = DiagnosticArray(status=[DiagnosticStatus(name="sim", message="running")])
    diagnostics.publish(health)  # before any episode: learning.mcap only
    assert wait_until(lambda: recorder.stats["received"].get("/diagnostics") == 1)
    steps = 4
    for k in range(steps + 1):
        state.publish(VesselState(episode=1, step=k, done=k == steps))
        if k == 0:  # the file is open before the first tf (the topics are not ordered)
            assert wait_until(lambda: recorder.stats["episodes"])
        tf.publish(TFMessage(transforms=[transform("odom", "base_link", float(k))]))
        if k == 2:
            diagnostics.publish(health)
    assert wait_until(lambda: recorder.stats["received"].get("/worker_0/vessel_state") == 5)
    assert wait_until(lambda: recorder.stats["received"].get("/worker_0/tf") == 5)
    assert wait_until(lambda: recorder.stats["received"].get("/diagnostics") == 2)

    def closed() -> bool:
        eps = recorder.stats["episodes"]
        return len(eps) == 1 and all(e["closed"] for e in eps.values())

    assert wait_until(closed, timeout=10.0)
    recorder.close()
    got = rosbags_messages(run_dir / "worker_0" / "episode_0001.mcap")
    body = [m.transforms[0] for m in got["/worker_0/tf"]]
    # by arrival: the topics are not ordered among each other, every tf message is in it
    assert sorted(t.transform.translation.x for t in body) == [float(k) for k in range(steps + 1)]
    assert {(t.header.frame_id, t.child_frame_id) for t in body} == {("odom", "base_link")}
    (tree,) = got["/worker_0/tf_static"]  # the latched tree at the file's start
    assert [(t.header.frame_id, t.child_frame_id) for t in tree.transforms] == [("map", "odom")]
    assert [s.status[0].name for s in got["/diagnostics"]] == ["sim"]  # the one of its episode
    summary = json.loads((run_dir / "recording.json").read_text())
    view = summary["episodes"]["worker_0/1"]["view_counts"]
    assert view["/diagnostics"] == 1 and view["/worker_0/tf"] == 5
    assert "/diagnostics" not in summary["episodes"]["worker_0/1"]["counts"]  # not the record
    learning = rosbags_messages(run_dir / "learning.mcap")
    assert [s.status[0].message for s in learning["/diagnostics"]] == ["running", "running"]
    assert summary["learning"]["counts"] == {"/learning_update": 0, "/diagnostics": 2}


def test_recorder__record_shared_topics_false__no_diagnostics_subscription(ros_context, tmp_path):
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("run_dir", value=str(tmp_path)),
            Parameter("record_shared_topics", value=False),
        ],
    )
    try:
        assert names.DIAGNOSTICS not in {s.topic_name for s in recorder.subscriptions}
    finally:
        recorder.destroy_node()
