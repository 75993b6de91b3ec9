"""LearnerNodeConfig: one source of defaults, mirrored onto the core config and ROS parameters."""

from __future__ import annotations

import dataclasses

import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common.config_io import ConfigError
from asv_common.ros_params import ConfigParameters
from asv_learner.config import LearnerConfig
from asv_learner.estimators import (
    FiniteDifferenceEstimator,
    LstdDpgEstimator,
    ParameterSpaceEstimator,
)
from asv_learner.learner_node_config import LearnerNodeConfig, load_node_config
from asv_mpc_controller.theta import THETA_LOWER, THETA_UPPER


def test_defaults__the_critic_mirrors_the_core_and_the_estimators_are_built() -> None:
    cfg = LearnerNodeConfig()
    node = cfg.learner_config()
    core = LearnerConfig()
    assert node == core
    assert (cfg.updates, cfg.episodes_per_update) == (13, 10)  # the paper's
    for field, value in (("updates", 0), ("episodes_per_update", 0), ("checkpoint_path", " ")):
        with pytest.raises(ConfigError, match=rf"^{field}: must"):
            dataclasses.replace(cfg, **{field: value})
    assert node.theta_lower == tuple(THETA_LOWER) and node.theta_upper == tuple(THETA_UPPER)
    est = cfg.make_estimator()
    assert isinstance(est, ParameterSpaceEstimator)
    assert (est.pairs, est.sigma) == (cfg.perturbation_pairs, cfg.perturbation_sigma)
    assert cfg.batch_episodes() == 2 * cfg.perturbation_pairs
    lstd = LearnerNodeConfig(estimator="lstd_dpg", averaging="per_episode", exploration_decay=0.5)
    est = lstd.make_estimator()
    assert isinstance(est, LstdDpgEstimator) and est.episodes == lstd.episodes_per_update
    assert est.config.averaging.value == "per_episode" and est.decay == 0.5
    assert est.exploration.enabled and est.exploration.space == "physical"
    assert lstd.batch_episodes() == lstd.episodes_per_update
    fd = LearnerNodeConfig(estimator="finite_difference", difference_pairs=20)
    est = fd.make_estimator()
    assert isinstance(est, FiniteDifferenceEstimator) and (est.pairs, est.step) == (20, 0.2)
    assert fd.batch_episodes() == 40
    exp = cfg.experiment_config()
    assert exp.step.learning_rate == cfg.learning_rate and exp.step.trust_region == cfg.trust_region
    assert exp.safety_check and exp.evaluation_episodes == cfg.evaluation_episodes


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("learning_rate", 0.0),
        ("difference_step", 0.0),
        ("difference_pairs", 13),
        ("estimator", "finite_differences"),
        ("exploration_decay", 1.5),
        ("trust_region", 0.0),
        ("momentum", 1.0),
        ("perturbation_sigma", 0.0),
        ("estimator", "spsa"),
        ("exploration_space", "polar"),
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
