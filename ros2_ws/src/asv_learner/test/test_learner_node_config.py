"""LearnerNodeConfig: one source of defaults, the core learning config nested (``learning.*``),
ROS parameters declared from it, renamed parameters refused naming their new name, removed
ones naming what replaces them."""

from __future__ import annotations

import dataclasses

import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common.config_io import ConfigError, from_mapping
from asv_common.ros_params import ConfigParameters
from asv_learner.config import REMOVED_FIELDS, LearnerConfig
from asv_learner.estimators import (
    FiniteDifferenceEstimator,
    LstdDpgEstimator,
    ParameterSpaceEstimator,
)
from asv_learner.experiment import StepRule
from asv_learner.learner_node_config import LearnerNodeConfig, check_renamed, load_node_config
from asv_mpc_controller.exploration import ExplorationConfig


def test_defaults__the_core_config_is_nested_and_the_estimators_are_built() -> None:
    cfg = LearnerNodeConfig()
    node = cfg.learning
    core = LearnerConfig()
    assert node == core
    # every default from the core object that reads it
    assert (cfg.perturbation_pairs, cfg.perturbation_sigma) == (
        ParameterSpaceEstimator.pairs,
        ParameterSpaceEstimator.sigma,
    )
    step = StepRule()
    assert (cfg.learning_rate, cfg.trust_region, cfg.momentum, cfg.backtracks, cfg.step_rule) == (
        step.learning_rate,
        step.trust_region,
        step.momentum,
        step.backtracks,
        step.rule,
    )
    assert (cfg.updates, cfg.episodes_per_update) == (13, 10)  # the paper's
    for field, value in (("updates", 0), ("episodes_per_update", 0), ("checkpoint_path", " ")):
        with pytest.raises(ConfigError, match=rf"^{field}: must"):
            dataclasses.replace(cfg, **{field: value})
    est = cfg.make_estimator()
    assert isinstance(est, ParameterSpaceEstimator)
    assert (est.pairs, est.sigma) == (cfg.perturbation_pairs, cfg.perturbation_sigma)
    assert cfg.batch_episodes() == 2 * cfg.perturbation_pairs
    learning = LearnerConfig(averaging="per_episode", exploration_decay=0.5)
    lstd = LearnerNodeConfig(estimator="lstd_dpg", learning=learning)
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
    assert exp.step == StepRule()  # every field of the step rule from the node's
    assert exp.safety_check and exp.evaluation_episodes == cfg.evaluation_episodes


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("learning_rate", 0.0),
        ("difference_step", 0.0),
        ("difference_pairs", 13),
        ("estimator", "finite_differences"),
        ("trust_region", 0.0),
        ("step_rule", "newton"),
        ("momentum", 1.0),
        ("perturbation_sigma", 0.0),
        ("estimator", "spsa"),
        ("episode_timeout", 0.0),
        ("service_retries", 0),
        ("worse_z", -1.0),
        ("worse_z", float("nan")),
    ],
)
def test_invalid_values__are_refused_naming_the_field(field: str, value) -> None:
    with pytest.raises(ConfigError, match=field):
        LearnerNodeConfig(**{field: value})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("exploration_decay", 1.5),
        ("exploration", {"space": "polar"}),
        ("exploration", {"angle_std": -0.1}),
        ("exploration", {"enabled": True}),
        ("exploration", {"seed": 4}),
        ("state_scale", [1.0, 2.0]),
        ("averaging", "mean"),
        ("gamma", 0.0),
    ],
)
def test_invalid_learning_values__are_refused_naming_the_nested_field(field: str, value) -> None:
    with pytest.raises(ConfigError, match=rf"^learning(: |\.){field}"):
        from_mapping(LearnerNodeConfig, {"learning": {field: value}})


def test_exploration__the_core_configs_settings_reach_the_controllers_config() -> None:
    core = LearnerConfig(exploration=ExplorationConfig(space="gaussian", margin=2.5))
    exploration = LearnerNodeConfig(learning=core).exploration()
    assert (exploration.space, exploration.margin, exploration.enabled) == ("gaussian", 2.5, True)


def test_exploration__nested_from_a_params_mapping_and_old_names_refused_with_the_new() -> None:
    cfg = from_mapping(
        LearnerNodeConfig, {"learning": {"exploration": {"std_fraction": 0.02, "angle_std": 0.1}}}
    )
    assert (cfg.exploration().std_fraction, cfg.exploration().angle_std) == (0.02, 0.1)
    with pytest.raises(ConfigError, match=r"exploration_space -> learning\.exploration\.space"):
        check_renamed(["exploration_space"])
    with pytest.raises(
        ConfigError, match=r"learning\.exploration_std_fraction -> learning\.exploration\.std_"
    ):
        check_renamed({"learning": {"exploration_std_fraction": 0.02}})
    check_renamed({"learning": {"exploration": {"std_fraction": 0.02}}})  # the new name passes


def test_refuse_worse__reaches_the_experiment_and_needs_safe_updates() -> None:
    default = LearnerNodeConfig().experiment_config()
    assert (default.refuse_worse, default.worse_z) == (False, 1.0)  # off, as the core's default
    on = LearnerNodeConfig(refuse_worse=True, worse_z=2.5).experiment_config()
    assert (on.refuse_worse, on.worse_z) == (True, 2.5)
    with pytest.raises(ConfigError, match="refuse_worse: needs safe_updates"):
        LearnerNodeConfig(refuse_worse=True, safe_updates=False)


def test_step_rule__the_papers_step_reaches_the_experiment() -> None:
    cfg = LearnerNodeConfig(step_rule="paper", learning_rate=1e-3, momentum=0.5, backtracks=1)
    step = cfg.experiment_config().step
    assert step == StepRule(learning_rate=1e-3, momentum=0.5, backtracks=1, rule="paper")


@pytest.mark.parametrize("field", sorted(REMOVED_FIELDS))
def test_removed_learning_field__refused_naming_its_replacement(field: str, tmp_path) -> None:
    """The step fields of the former test-only update (and the theta box) are the step
    rule's: a params file or override that sets one as ``learning.*`` is told where they went."""
    value = [0.0] * 14 if field.startswith("theta_") else 0.1
    message = rf"learning\.{field}: no longer a field; use "
    with pytest.raises(ConfigError, match=message):
        check_renamed({"learning": {field: value}})
    with pytest.raises(ConfigError, match=message):
        check_renamed([f"learning.{field}"])  # names only (a mission preset's)
    path = tmp_path / "params.yaml"
    params = {"learning": {"ridge": 1e-3, field: value}}
    path.write_text(yaml.safe_dump({"asv_learner": {"ros__parameters": params}}))
    with pytest.raises(ConfigError, match=rf"params\.yaml: {message}"):
        load_node_config(path)
    if field not in ("learning_rate", "trust_region"):  # the node's own step parameters
        with pytest.raises(ConfigError, match=rf"^{field}: no longer a field; use "):
            check_renamed([field])  # the flat name of before the nesting


def test_removed_dpg_step_value__refused_naming_step_rule(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"learning\.dpg_step: 'trust_region' .* step_rule"):
        check_renamed({"learning": {"dpg_step": "trust_region"}})
    with pytest.raises(ConfigError, match=r"learning\.dpg_step: 'trust_region' .* step_rule"):
        check_renamed({"learning.dpg_step": Parameter("learning.dpg_step", value="trust_region")})
    check_renamed({"learning": {"dpg_step": "natural"}})  # a direction passes
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({"step_rule": "paper", "learning": {"dpg_step": "natural"}}))
    cfg = load_node_config(path)
    assert (cfg.step_rule, cfg.learning.dpg_step) == ("paper", "natural")


def test_ros_parameters__declared_from_the_dataclass_and_validated(ros_context) -> None:
    node = Node(
        "cfg_probe",
        context=ros_context,
        parameter_overrides=[
            Parameter("episodes_per_update", value=3),
            Parameter("learning.averaging", value="per_episode"),
            Parameter("learning.state_scale", value=[1.0] * 6),
        ],
    )
    try:
        params = ConfigParameters(node, LearnerNodeConfig)
        assert params.config.episodes_per_update == 3
        assert params.config.learning.averaging == "per_episode"
        assert params.config.learning.state_scale == (1.0,) * 6
        flat = {f.name for f in dataclasses.fields(LearnerNodeConfig)} - {"learning"}
        nested = {f"learning.{f.name}" for f in dataclasses.fields(LearnerConfig)}
        nested -= {"learning.exploration"}  # a nested config: its fields are the parameters
        nested |= {f"learning.exploration.{f.name}" for f in dataclasses.fields(ExplorationConfig)}
        assert set(params.names) == flat | nested  # every field is a parameter
        assert node.get_parameter("learning_rate").value == LearnerNodeConfig().learning_rate
        assert node.get_parameter("step_rule").value == "trust_region"
        assert node.get_parameter("learning.gamma").value == 1.0
        assert node.describe_parameter("updates").read_only
        assert "one of" in node.describe_parameter("learning.averaging").additional_constraints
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
    nested = tmp_path / "nested.yaml"
    nested.write_text(
        yaml.safe_dump({"asv_learner": {"ros__parameters": {"learning": {"ridge": 1e-3}}}})
    )
    assert load_node_config(nested).learning.ridge == 1e-3
    renamed = tmp_path / "renamed.yaml"
    renamed.write_text(yaml.safe_dump({"updates": 4, "gamma": 0.9, "ridge": 1e-3}))
    with pytest.raises(ConfigError, match=r"gamma -> learning.gamma, ridge -> learning.ridge"):
        load_node_config(renamed)


def test_learner_node__a_renamed_parameter_is_refused_with_its_new_name(ros_context) -> None:
    from asv_learner.learner_node import LearnerNode

    with pytest.raises(ConfigError, match=r"bootstrap_truncated -> learning.bootstrap_truncated"):
        LearnerNode(
            context=ros_context,
            parameter_overrides=[Parameter("bootstrap_truncated", value=True)],
            autostart=False,
        )


def test_learner_node__a_removed_learning_parameter_is_refused_naming_its_replacement(
    ros_context,
) -> None:
    from asv_learner.learner_node import LearnerNode

    with pytest.raises(ConfigError, match=r"learning\.learning_rate: no longer a field; use "):
        LearnerNode(
            context=ros_context,
            parameter_overrides=[Parameter("learning.learning_rate", value=1e-3)],
            autostart=False,
        )
