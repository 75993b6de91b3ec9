"""``asv_learner.learner_status``: the learner's status mapping as its typed message
``asv_msgs/LearnerStatus`` and back (what the monitor keeps), and the message in a recording
decoded by ``rosbags`` from the installed definition."""

from __future__ import annotations

import math

import pytest
from builtin_interfaces.msg import Time

from asv_learner.learner_status import MESSAGE_COUNTS, status_fields, status_message
from asv_msgs.msg import LearnerStatus

COLLECTING = {
    "phase": "collecting",
    "updates": 13,
    "update": 2,
    "of": 16,
    "episode": 3,
    "worker": "/worker_1",
    "J": [812.4, 790.1],
    "messages": {"gaps": 1, "duplicates": 2, "out_of_order": 0, "late": 4},
    "workers": ["/worker_0"],
    "lost_workers": ["/worker_1"],
    "lost": [{"worker": "/worker_1", "reason": "its simulator died", "update": 2}],
}


def test_status_message__collecting__every_field_typed():
    msg = status_message(COLLECTING, Time(sec=3, nanosec=5))
    assert isinstance(msg, LearnerStatus)
    fields = status_fields(msg)
    assert fields == {
        "stamp_ns": 3_000_000_005,
        "phase": "collecting",
        "update": 2,
        "updates": 13,
        "episode": 3,
        "episodes_of": 16,
        "worker": "/worker_1",
        "episode_costs": [812.4, 790.1],
        "update_j": [],
        "evaluation_j": [],
        "final_j": fields["final_j"],  # NaN: no final episode yet
        "workers": ["/worker_0"],
        "lost_workers": ["/worker_1"],
        "lost_reasons": ["its simulator died"],
        "lost_in_update": [2],
        "error": "",
        "gaps": 1,
        "duplicates": 2,
        "out_of_order": 0,
        "late": 4,
    }
    assert math.isnan(fields["final_j"])


def test_status_message__done__per_update_j_and_unknowns_as_nan():
    done = {
        **COLLECTING,
        "phase": "done",
        "J": [800.0, None],
        "J_evaluation": [850.0, None, 801.5],
        "final_J": 799.0,
    }
    fields = status_fields(status_message(done))
    assert fields["episode_costs"] == []  # in done, J is every update's batch mean
    assert fields["update_j"][0] == 800.0 and math.isnan(fields["update_j"][1])
    assert fields["evaluation_j"][::2] == [850.0, 801.5] and math.isnan(fields["evaluation_j"][1])
    assert fields["final_j"] == 799.0


def test_status_message__starting_and_error__defaults_and_reason():
    fields = status_fields(status_message({}))
    assert fields["phase"] == "starting" and fields["updates"] == 0 and fields["worker"] == ""
    assert all(fields[k] == 0 for k in MESSAGE_COUNTS)
    error = status_fields(status_message({"phase": "error", "error": "LearnerError: no worker"}))
    assert error["phase"] == "error" and error["error"] == "LearnerError: no worker"
    # names of lost workers without their details (an older status): reasons empty
    names_only = status_fields(status_message({"lost_workers": ["/worker_3"]}))
    assert names_only["lost_workers"] == ["/worker_3"] and names_only["lost_reasons"] == [""]


def test_learner_status__a_recorded_message_decodes_with_rosbags(tmp_path):
    """Written as the recorder writes any topic (CDR + the installed .msg definition),
    read back with rosbags: the typed status is readable by standard tools."""
    pytest.importorskip("rosbags")
    from rclpy.serialization import serialize_message
    from rosbags.highlevel import AnyReader

    from asv_recording.mcap_episode_writer import McapEpisodeWriter

    path = tmp_path / "learning.mcap"
    msg = status_message({**COLLECTING, "phase": "done", "final_J": 799.0})
    writer = McapEpisodeWriter(path, {"/learner_status": "asv_msgs/msg/LearnerStatus"})
    writer.write("/learner_status", serialize_message(msg), 1)
    writer.close()
    with AnyReader([path]) as reader:
        (conn, _, raw), *rest = list(reader.messages())
        decoded = reader.deserialize(raw, conn.msgtype)
    assert rest == [] and conn.msgtype == "asv_msgs/msg/LearnerStatus"
    assert decoded.phase == "done" and decoded.final_j == 799.0
    assert list(decoded.lost_reasons) == ["its simulator died"] and decoded.late == 4


def test_status_message__phase_enum__value_on_the_wire_and_in_json():
    import json

    from asv_learner.learner_diagnostics import learner_diagnostic
    from asv_learner.learner_phase import PHASES, LearnerPhase

    assert PHASES == (
        "starting",
        "waiting",
        "collecting",
        "evaluating",
        "updating",
        "done",
        "error",
        "stopped",
    )
    done = {**COLLECTING, "phase": LearnerPhase.DONE, "J": [800.0]}
    msg = status_message(done)
    assert msg.phase == "done" and type(msg.phase) is str
    assert list(msg.update_j) == [800.0] and list(msg.episode_costs) == []  # done's branch
    assert json.loads(json.dumps({"phase": LearnerPhase.UPDATING})) == {"phase": "updating"}
    # a received string compares equal to the enum (the monitor's and mission's comparisons)
    assert status_fields(msg)["phase"] == LearnerPhase.DONE
    diag = learner_diagnostic(
        "learner", "", {"phase": LearnerPhase.ERROR, "error": "x"}, {}, {}, {}
    )
    assert diag.message == "error: x"
