"""Topic -> channel mapping: the planned names per namespace, types from the graph, schemas."""

from __future__ import annotations

import dataclasses

import pytest

from asv_common import names
from asv_live.bridge_config import BridgeConfig
from asv_live.topics import channel_spec, graph_types, plan_topics
from asv_recording.msg_definitions import SEPARATOR, MessageDefinitionError, full_definition

STANDARD = [f"/{t}" for t in names.STANDARD_TOPICS]


def test_plan__single_stack__everything_in_the_root_namespace():
    plans = plan_topics(BridgeConfig(), "/", ["/"])
    assert list(plans) == [
        "/learning_update",
        "/learner_status",
        "/diagnostics",
        "/vessel_state",
        "/thruster_command",
        "/policy_sensitivity",
        *STANDARD,
    ]
    latched = sorted(n for n, p in plans.items() if p.latched)
    expected = [f"/{t}" for t in (*names.LATCHED_STANDARD_TOPICS, "learning_update")]
    assert latched == sorted([*expected, "/learner_status"])
    assert plans["/odom"].worker == "/" and plans["/learning_update"].worker is None


def test_plan__workers__worker_topics_per_namespace_the_others_once():
    plans = plan_topics(BridgeConfig(), "/", ["/worker_0", "/worker_1"])
    worker_topics = BridgeConfig().worker_topics
    for ns in ("/worker_0", "/worker_1"):
        assert [n for n, p in plans.items() if p.worker == ns] == [
            f"{ns}/{t}" for t in worker_topics
        ]
        assert plans[f"{ns}/reference_path"].latched and not plans[f"{ns}/odom"].latched
    assert [n for n, p in plans.items() if p.worker is None] == [
        "/learning_update",
        "/learner_status",
        "/diagnostics",
    ]
    assert "/vessel_state" not in plans


def test_plan__bridge_in_a_namespace__relative_names_resolve_there_absolute_stay():
    cfg = dataclasses.replace(BridgeConfig(), worker_topics=("vessel_state",))
    plans = plan_topics(cfg, "/site_a", ["", "worker_2"])  # '' = its own, relative = inside
    assert list(plans) == [
        "/site_a/learning_update",
        "/site_a/learner_status",
        "/diagnostics",
        "/site_a/vessel_state",
        "/site_a/worker_2/vessel_state",
    ]


def test_graph_types__one_type_forwarded_several_refused_unplanned_ignored():
    graph = [
        ("/vessel_state", ["asv_msgs/msg/VesselState"]),
        ("/odom", ["nav_msgs/msg/Odometry", "std_msgs/msg/String"]),
        ("/rosout", ["rcl_interfaces/msg/Log"]),
    ]
    found, refused = graph_types(["/vessel_state", "/odom", "/thruster_command"], graph)
    assert found == {"/vessel_state": "asv_msgs/msg/VesselState"}
    assert list(refused) == ["/odom"] and "several types" in refused["/odom"]


def test_channel_spec__cdr_with_the_full_ros2msg_definition():
    spec = channel_spec("/worker_0/vessel_state", "asv_msgs/msg/VesselState")
    assert (spec.topic, spec.schema_name) == ("/worker_0/vessel_state", "asv_msgs/msg/VesselState")
    assert (spec.schema_encoding, spec.message_encoding) == ("ros2msg", "cdr")
    assert spec.schema == full_definition("asv_msgs/msg/VesselState")  # as in the MCAP files
    assert f"{SEPARATOR}\nMSG: std_msgs/Header\n" in spec.schema
    assert channel_spec("/x", "asv_msgs/VesselState").schema_name == "asv_msgs/msg/VesselState"


@pytest.mark.parametrize(
    "type_name",
    [
        names.VESSEL_STATE_TYPE,
        names.THRUSTER_COMMAND_TYPE,
        names.POLICY_SENSITIVITY_TYPE,
        names.LEARNING_UPDATE_TYPE,
        "std_msgs/msg/String",
        *sorted(set(names.STANDARD_TOPICS.values())),
        names.DIAGNOSTIC_ARRAY_TYPE,
    ],
)
def test_channel_spec__every_default_topics_type_has_its_definition_installed(type_name):
    spec = channel_spec("/t", type_name)  # raises if a .msg file of the type is missing
    assert spec.schema.strip()


def test_channel_spec__unknown_type_raises():
    with pytest.raises(MessageDefinitionError):
        channel_spec("/t", "no_such_pkg/msg/Nothing")
