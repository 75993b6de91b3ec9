"""Definition texts, the MCAP episode writer and the episode routing (no DDS involved)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from visualization_msgs.msg import MarkerArray

from asv_common import standard_msgs as sm
from asv_msgs.msg import ThrusterCommand, VesselState
from asv_recording.bag_reader import read_episode, read_raw
from asv_recording.mcap_episode_writer import EpisodeRecorder, McapEpisodeWriter
from asv_recording.msg_definitions import (
    SEPARATOR,
    MessageDefinitionError,
    field_types,
    full_definition,
    msg_text,
)

TOPICS = {"/vessel_state": "asv_msgs/msg/VesselState", "/cmd": "asv_msgs/msg/ThrusterCommand"}


def state(episode: int, step: int, done: bool = False) -> VesselState:
    msg = VesselState(episode=episode, step=step, done=done, stage_cost=0.5 * step)
    msg.header.frame_id = "ned"
    msg.header.stamp.sec, msg.header.stamp.nanosec = step, 1000 * episode
    msg.eta = [float(step), -2.0 * step, 0.1]
    return msg


def command(episode: int, step: int) -> ThrusterCommand:
    msg = ThrusterCommand(episode=episode, step=step, source=ThrusterCommand.SOURCE_MPC)
    msg.force = [1.0, 2.0 + step, 3.0]
    return msg


def write_episode(path: Path, steps: int, chunk_size: int = 1024, **kwargs) -> McapEpisodeWriter:
    writer = McapEpisodeWriter(path, TOPICS, chunk_size=chunk_size, **kwargs)
    for k in range(steps):
        writer.write("/vessel_state", serialize_message(state(1, k)), 1_000 + 10 * k)
        writer.write("/cmd", serialize_message(command(1, k)), 1_005 + 10 * k, 1_004 + 10 * k)
    return writer


def test_definition__policy_sensitivity__has_header_then_time_once():
    text = full_definition("asv_msgs/msg/PolicySensitivity")
    assert text.startswith(msg_text("asv_msgs/PolicySensitivity").rstrip("\n"))
    lines = text.splitlines()
    assert [ln for ln in lines if ln.startswith("MSG: ")] == [
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    header_at = lines.index("MSG: std_msgs/Header")
    assert lines[header_at - 1] == SEPARATOR == "=" * 80
    assert "builtin_interfaces/Time stamp" in lines[header_at:]
    assert "uint32 nanosec" in lines[lines.index("MSG: builtin_interfaces/Time") :]
    assert full_definition("asv_msgs/PolicySensitivity") == text


def test_definition__field_types__arrays_bounds_constants_same_package():
    text = "uint8 A=1\nHeader h # own package\nstd_msgs/String[] s\nstring<=5 n\npkg/T[<=3] t\n"
    assert field_types(text, "mine") == ["mine/Header", "std_msgs/String", "pkg/T"]


def test_definition__unknown_type__clear_error():
    with pytest.raises(MessageDefinitionError, match="NoSuchType"):
        full_definition("asv_msgs/msg/NoSuchType")
    with pytest.raises(MessageDefinitionError, match="not a message type"):
        full_definition("vessel state")


def test_writer__layout__rosbag2_profile_schemas_channels_counts(tmp_path):
    path = tmp_path / "episode_0001.mcap"
    writer = write_episode(path, 30)
    assert writer.close({"episode": "1"}) == {"/vessel_state": 30, "/cmd": 30}
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == set(TOPICS.values())
        assert {s.encoding for s in schemas.values()} == {"ros2msg"}
        assert schemas["asv_msgs/msg/VesselState"].data.decode() == full_definition(
            "asv_msgs/msg/VesselState"
        )
        assert {c.topic: c.message_encoding for c in summary.channels.values()} == {
            "/vessel_state": "cdr",
            "/cmd": "cdr",
        }
        assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
        assert summary.statistics.message_count == 60
        assert len(summary.chunk_indexes) > 2  # small chunks
        times = [(m.log_time, m.publish_time) for _, c, m in reader.iter_messages(["/cmd"])]
        assert times[:2] == [(1_005, 1_004), (1_015, 1_014)]
    episode = read_raw(path)
    assert episode.complete and episode.metadata["asv_recording"] == {"episode": "1"}
    decoded = read_episode(path)
    assert [m.step for _, m in decoded["/vessel_state"]] == list(range(30))
    assert decoded["/cmd"][7][1] == command(1, 7)
    assert decoded["/vessel_state"][7] == (1_070, state(1, 7))


def test_writer__chunks_reach_disk_before_close(tmp_path):
    path = tmp_path / "open.mcap"
    writer = write_episode(path, 40, chunk_size=1024)
    writer.write("/vessel_state", serialize_message(state(1, 40)), 2_000)  # < 1 chunk: pending
    assert writer.chunks_flushed >= 3
    partial = read_raw(path, allow_truncated=True)  # what a killed recorder leaves
    assert "without a footer" in partial.problem
    assert 0 < len(partial.messages) < 81
    writer.flush()
    assert len(read_raw(path, allow_truncated=True).messages) == 81
    writer.close()
    assert read_raw(path).complete


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_writer__rosbags_reads_it(tmp_path, compression):
    path = tmp_path / "e.mcap"
    write_episode(path, 12, compression=compression).close()
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        states = [
            reader.deserialize(raw, c.msgtype)
            for c, _, raw in reader.messages()
            if c.topic == "/vessel_state"
        ]
    assert [s.step for s in states] == list(range(12))
    assert states[5].eta.tolist() == [5.0, -10.0, 0.1] and states[5].header.frame_id == "ned"


def test_writer__never_overwrites(tmp_path):
    (tmp_path / "e.mcap").write_bytes(b"precious")
    with pytest.raises(FileExistsError):
        McapEpisodeWriter(tmp_path / "e.mcap", TOPICS)
    assert (tmp_path / "e.mcap").read_bytes() == b"precious"


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_episode_recorder__routing_grace_late_and_summary(tmp_path):
    clock = FakeClock()
    rec = EpisodeRecorder(
        tmp_path,
        TOPICS,
        {"/learning_update": "asv_msgs/msg/LearningUpdate"},
        grace_period=1.0,
        flush_period=0.0,
        clock=clock,
    )
    raw = serialize_message
    for k in range(3):
        rec.record("/vessel_state", raw(state(1, k)), k, episode=1, step=k, done=k == 2)
        if k < 2:
            rec.record("/cmd", raw(command(1, k)), k, episode=1, step=k)
    clock.t += 0.5
    rec.record("/cmd", raw(command(1, 5)), 9, episode=1, step=5)  # in grace, a gap of 3 steps
    clock.t += 0.9
    assert rec.poll() == []  # grace counts from the last message
    rec.record("/vessel_state", raw(state(2, 0)), 10, episode=2, step=0)
    rec.record("/learning_update", b"\x00\x01\x00\x00" + bytes(100), 11)
    clock.t += 0.2
    assert rec.poll() == ["1"]
    assert rec.record("/cmd", raw(command(1, 6)), 12, episode=1, step=6) == "late"
    rec.record("/vessel_state", raw(state(3, 0)), 13, episode=3, step=0)  # 2 ends: superseded
    clock.t += 1.0
    assert rec.poll() == ["2"]
    rec.close()
    stats = json.loads((tmp_path / "recording.json").read_text())
    assert stats == rec.stats
    ep1, ep2, ep3 = (stats["episodes"][k] for k in ("1", "2", "3"))
    assert ep1["counts"] == {"/vessel_state": 3, "/cmd": 3} and ep1["close_reason"] == "done"
    assert ep1["step_gaps"] == {"/cmd": 3} and ep1["late_written_apart"] == {"/cmd": 1}
    assert ep2["close_reason"] == "later episode started" and not ep2["done_recorded"]
    assert ep3["close_reason"] == "shutdown" and ep3["file"] == "episode_0003.mcap"
    assert stats["learning"] == {
        "file": "learning.mcap",
        "counts": {"/learning_update": 1},
        "closed": True,
    }
    assert stats["late_written_apart"] == {"/cmd": 1} and stats["errors"] == {}
    assert read_raw(tmp_path / "episode_0001.mcap").counts() == {"/vessel_state": 3, "/cmd": 3}
    # the late message is kept apart, not dropped
    assert ep1["late_file"] == "late_episode_0001.mcap" and ep2["late_file"] is None
    late = read_raw(tmp_path / "late_episode_0001.mcap")
    assert late.counts() == {"/vessel_state": 0, "/cmd": 1}  # every topic has its channel
    assert "episode 2: episode_0002.mcap closed (later episode started)" in rec.summary()


def test_episode_recorder__flush_period_bounds_what_a_crash_loses(tmp_path):
    clock = FakeClock()
    rec = EpisodeRecorder(tmp_path, TOPICS, chunk_size=1 << 20, flush_period=5.0, clock=clock)
    rec.record("/vessel_state", serialize_message(state(1, 0)), 1, episode=1, step=0)
    path = tmp_path / "episode_0001.mcap"
    clock.t += 4.9
    rec.poll()
    assert read_raw(path, allow_truncated=True).messages == []
    clock.t += 0.1
    rec.poll()
    assert len(read_raw(path, allow_truncated=True).messages) == 1
    rec.close()


def test_episode_recorder__existing_file__new_name(tmp_path):
    (tmp_path / "episode_0001.mcap").write_bytes(b"old run")
    rec = EpisodeRecorder(tmp_path, TOPICS)
    rec.record("/vessel_state", serialize_message(state(1, 0)), 1, episode=1, step=0)
    rec.close()
    assert (tmp_path / "episode_0001.mcap").read_bytes() == b"old run"
    assert read_raw(tmp_path / "episode_0001-1.mcap").counts()["/vessel_state"] == 1


def test_episode_recorder__exact_repeats_once__other_content_kept_and_counted(tmp_path):
    rec = EpisodeRecorder(tmp_path, TOPICS, flush_period=0.0)
    raw = serialize_message
    assert rec.record("/vessel_state", raw(state(1, 0)), 1, episode=1, step=0) == "written"
    # the simulator resends a state without a command: the same message, counted once
    assert rec.record("/vessel_state", raw(state(1, 0)), 2, episode=1, step=0) == "repeat"
    assert rec.record("/cmd", raw(command(1, 0)), 3, episode=1, step=0) == "written"
    assert rec.record("/cmd", raw(command(1, 0)), 4, episode=1, step=0) == "repeat"
    conflicting = command(1, 0)
    conflicting.force = [9.0, 9.0, 9.0]  # same step, other content: no repeat, kept
    assert rec.record("/cmd", raw(conflicting), 5, episode=1, step=0) == "written"
    rec.record("/vessel_state", raw(state(1, 1, done=True)), 6, episode=1, step=1, done=True)
    rec.close()
    entry = rec.stats["episodes"]["1"]
    assert entry["counts"] == {"/vessel_state": 2, "/cmd": 2}
    assert entry["repeats_not_written"] == {"/vessel_state": 1, "/cmd": 1}
    assert entry["step_repeats"] == {"/cmd": 1}  # the conflicting message
    assert rec.stats["repeats_not_written"] == {"/vessel_state": 1, "/cmd": 1}
    assert read_raw(tmp_path / "episode_0001.mcap").counts() == {"/vessel_state": 2, "/cmd": 2}


def test_episode_recorder__simulator_restart__reused_ids_recorded_in_files_of_their_own(tmp_path):
    clock = FakeClock()
    rec = EpisodeRecorder(
        tmp_path,
        TOPICS,
        grace_period=1.0,
        flush_period=0.0,
        clock=clock,
        start_topics=["/vessel_state"],
    )
    raw = serialize_message

    def run(episode: int, steps: int, first_x: float, done: bool) -> None:
        for k in range(steps + 1):
            msg = state(episode, k, done=done and k == steps)
            msg.eta[0] += first_x  # another simulator: other states
            assert rec.record("/vessel_state", raw(msg), k, episode=episode, step=k, done=msg.done)
            if k < steps:
                rec.record("/cmd", raw(command(episode, k)), k, episode=episode, step=k)

    run(1, 3, 0.0, done=True)
    run(2, 2, 0.0, done=False)  # the simulator dies in episode 2
    clock.t += 5.0
    assert rec.poll() == ["1"]  # episode 2 is open: no later episode, no done state
    # the restarted simulator's episode 1 (its first command may overtake its first state:
    # a step 0 of an id whose file is closed is a new episode too, not a late message), then 2
    assert rec.record("/cmd", raw(command(1, 0)), 0, episode=1, step=0) == "written"
    run(1, 2, 100.0, done=True)
    run(2, 3, 100.0, done=True)
    clock.t += 5.0
    rec.poll()
    rec.close()
    stats = rec.stats
    assert list(stats["episodes"]) == ["1", "2", "1-1", "2-1"]
    assert stats["late_written_apart"] == {} and stats["repeats_not_written"] == {"/cmd": 1}
    expected = {"1": (4, 3), "2": (3, 2), "1-1": (3, 2), "2-1": (4, 3)}
    for key, (states, commands) in expected.items():
        entry = stats["episodes"][key]
        assert entry["counts"] == {"/vessel_state": states, "/cmd": commands}, key
        assert entry["step_repeats"] == entry["step_gaps"] == {}, key
        steps = [m.step for _, m in read_episode(tmp_path / entry["file"])["/vessel_state"]]
        assert steps == list(range(states)), key
    assert stats["episodes"]["2"]["close_reason"] == "episode id reused (the simulator restarted)"
    assert stats["episodes"]["1-1"]["file"] == "episode_0001-1.mcap"
    assert stats["episodes"]["2-1"]["close_reason"] == "done"


def test_episode_recorder__view_topics__current_file_latched_at_every_start(tmp_path):
    clock = FakeClock()
    view = {
        "/odom": "nav_msgs/msg/Odometry",
        "/scenario_markers": "visualization_msgs/msg/MarkerArray",
    }
    rec = EpisodeRecorder(tmp_path, {}, grace_period=1.0, flush_period=0.0, clock=clock)
    rec.add_worker("/", TOPICS, ["/vessel_state"], view_topics=view, latched=["/scenario_markers"])
    raw = serialize_message
    markers = raw(MarkerArray(markers=[sm.delete_all_marker(Time(sec=1))]))
    # before any episode: the latched scene is held for the first file, an odometry is not
    assert rec.record_view("/scenario_markers", markers, 1) == "held"
    assert rec.record_view("/odom", raw(sm.odometry([0, 0, 0], [0, 0, 0], Time())), 2) == "held"
    for episode in (1, 2):
        for k in range(3):
            log = 10 * episode + k
            rec.record("/vessel_state", raw(state(episode, k)), log, episode=episode, step=k)
            odom = sm.odometry([float(k), 0.0, 0.0], [0.0, 0.0, 0.0], Time(sec=k))
            assert rec.record_view("/odom", raw(odom), log) == "written"
        clock.t += 2.0  # the next episode's first state ends this one; grace passes later
    rec.close()
    stats = rec.stats
    for key in ("1", "2"):
        entry = stats["episodes"][key]
        assert entry["counts"] == {"/vessel_state": 3, "/cmd": 0}  # the record, unchanged
        assert entry["view_counts"] == {"/scenario_markers": 1, "/odom": 3}
        got: dict[str, list] = {}
        with AnyReader([tmp_path / entry["file"]]) as reader:
            for connection, _, data in reader.messages():
                got.setdefault(connection.topic, []).append(
                    reader.deserialize(data, connection.msgtype)
                )
        assert [m.pose.pose.position.y for m in got["/odom"]] == [0.0, 1.0, 2.0]  # x_n -> y
        assert got["/scenario_markers"][0].markers[0].action == 3  # DELETEALL: the scene
    assert stats["view_unattached"] == {"/odom": 1}
    assert stats["view_topics"] == view


def test_read_episode__matching_relative_names_leaves_the_other_topics_out(tmp_path):
    writer = McapEpisodeWriter(
        tmp_path / "e.mcap",
        {**TOPICS, "/worker_2/odom": "nav_msgs/msg/Odometry"},
    )
    writer.write("/vessel_state", serialize_message(state(1, 0)), 1)
    writer.write("/cmd", serialize_message(command(1, 0)), 2)
    writer.write("/worker_2/odom", serialize_message(sm.odometry([1, 2, 0], [0, 0, 0], Time())), 3)
    writer.close()
    every = read_episode(tmp_path / "e.mcap")
    assert set(every) == {"/vessel_state", "/cmd", "/worker_2/odom"}
    only = read_episode(tmp_path / "e.mcap", matching=["vessel_state", "odom"])
    assert set(only) == {"/vessel_state", "/worker_2/odom"}  # relative: in any namespace
    assert only["/worker_2/odom"][0][1].pose.pose.position.x == 2.0
    both = read_episode(tmp_path / "e.mcap", topics=["/cmd", "/vessel_state"], matching=["cmd"])
    assert set(both) == {"/cmd"}  # topics and matching together: both must hold
