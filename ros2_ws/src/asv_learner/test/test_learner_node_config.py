"""LearnerNodeConfig: one source of defaults, mirrored onto the core config and ROS parameters."""

from __future__ import annotations

import dataclasses

import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_learner.config import LearnerConfig
from asv_learner.learner_node_config import LearnerNodeConfig, load_node_config
from asv_mpc_controller.theta import THETA_LOWER, THETA_UPPER
from asv_sim.config_io import ConfigError
from asv_sim.ros_params import ConfigParameters


def test_defaults__mirror_the_core_except_the_documented_relative_cap() -> None:
    node = LearnerNodeConfig().learner_config()
    core = LearnerConfig()
    assert node.max_relative_change == 0.1 and core.max_relative_change is None
    assert dataclasses.replace(node, max_relative_change=None) == core
    assert node.theta_lower == tuple(THETA_LOWER) and node.theta_upper == tuple(THETA_UPPER)
    paper = LearnerNodeConfig(max_relative_change=0.0, trust_region=0.0).learner_config()
    assert paper.max_relative_change is None and paper.trust_region is None
    capped = LearnerNodeConfig(trust_region=0.5, averaging="per_episode").learner_config()
    assert capped.trust_region == 0.5 and capped.averaging.value == "per_episode"


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("learning_rate", 0.0),
        ("exploration_decay", 1.5),
        ("trust_region", -1.0),
        ("state_scale", (1.0, 2.0)),
        ("episode_timeout", 0.0),
        ("service_retries", 0),
    ],
)
def test_invalid_values__are_refused_naming_the_field(field: str, value) -> None:
    with pytest.raises(ConfigError, match=field):
        LearnerNodeConfig(**{field: value})


def test_ros_parameters__declared_from_the_dataclass_and_validated(ros_context) -> None:
    node = Node(
        "cfg_probe",
        context=ros_context,
        parameter_overrides=[Parameter("episodes_per_update", value=3)],
    )
    try:
        params = ConfigParameters(node, LearnerNodeConfig)
        assert params.config.episodes_per_update == 3
        assert set(params.names) == {f.name for f in dataclasses.fields(LearnerNodeConfig)}
        assert node.get_parameter("learning_rate").value == LearnerNodeConfig().learning_rate
        assert node.describe_parameter("updates").read_only
    finally:
        node.destroy_node()


def test_load_node_config__flat_mapping_and_ros_params_file(tmp_path) -> None:
    flat = tmp_path / "flat.yaml"
    flat.write_text(yaml.safe_dump({"learning_rate": 0.01, "updates": 4}))
    ros = tmp_path / "ros.yaml"
    ros.write_text(yaml.safe_dump({"asv_learner": {"ros__parameters": {"updates": 4}}}))
    assert load_node_config(flat) == LearnerNodeConfig(learning_rate=0.01, updates=4)
    assert load_node_config(ros) == LearnerNodeConfig(updates=4)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text(yaml.safe_dump({"learning_rat": 0.01}))
    with pytest.raises(ConfigError, match="learning_rat"):
        load_node_config(unknown)
