"""BridgeConfig: defaults from asv_common.names, validation naming the field, ROS parameters."""

from __future__ import annotations

import dataclasses

import pytest

from asv_common import names
from asv_common.config_io import ConfigError, from_mapping
from asv_common.ros_params import parameter_fields
from asv_live.bridge_config import BridgeConfig, ws_url


def test_defaults__localhost_8765_the_stacks_topics():
    cfg = BridgeConfig()
    assert (cfg.host, cfg.port, cfg.url) == ("127.0.0.1", 8765, "ws://127.0.0.1:8765")
    assert cfg.topics == ("learning_update", "learner_status", "/diagnostics")
    assert cfg.worker_topics[:3] == ("vessel_state", "thruster_command", "policy_sensitivity")
    assert set(cfg.worker_topics[3:]) == set(names.STANDARD_TOPICS)
    assert set(names.LATCHED_STANDARD_TOPICS) < set(cfg.latched_topics)
    assert {"learning_update", "learner_status"} < set(cfg.latched_topics)  # as published
    assert cfg.workers == ("",) and cfg.discover_workers


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"host": ""}, "host"),
        ({"host": "local host"}, "host"),
        ({"port": -1}, "port"),
        ({"port": 65536}, "port"),
        ({"topics": ("bad name",)}, "topics"),
        ({"topics": ("1st",)}, "topics"),
        ({"topics": ("a//b",)}, "topics"),
        ({"topics": ("~/private",)}, "topics"),
        ({"topics": ("x", "x")}, "topics"),
        ({"worker_topics": ("/vessel_state",)}, "worker_topics"),
        ({"worker_topics": ("learning_update",)}, "worker_topics"),  # also in topics
        ({"topics": (), "worker_topics": (), "latched_topics": ()}, "topics"),
        ({"latched_topics": ("no such",)}, "latched_topics"),
        ({"workers": ("bad ns",)}, "workers"),
        ({"workers": ("/worker_0", "worker_0")}, "workers"),
        ({"worker_service": " "}, "worker_service"),
        ({"qos_depth": 0}, "qos_depth"),
        ({"discovery_period": 0.0}, "discovery_period"),
    ],
)
def test_bad_values__rejected_naming_the_field(changes, field):
    with pytest.raises(ConfigError, match=rf"^{field}: "):
        dataclasses.replace(BridgeConfig(), **changes)


def test_from_mapping__types_checked():
    assert from_mapping(BridgeConfig, {"port": 0, "workers": ["/worker_0"]}).port == 0
    with pytest.raises(ConfigError, match="port: expected an integer"):
        from_mapping(BridgeConfig, {"port": "8765"})


def test_ros_parameters__one_per_field_read_only_with_ranges():
    fields = {p.name: p for p in parameter_fields(BridgeConfig)}
    assert set(fields) == {f.name for f in dataclasses.fields(BridgeConfig)}
    assert all(p.descriptor.read_only for p in fields.values())
    (port_range,) = fields["port"].descriptor.integer_range
    assert (port_range.from_value, port_range.to_value) == (0, 65535)
    assert fields["topics"].default == ["learning_update", "learner_status", "/diagnostics"]


def test_ws_url__ipv6_in_brackets():
    assert ws_url("::1", 9000) == "ws://[::1]:9000"
    assert ws_url("localhost", 0) == "ws://localhost:0"
