"""LearnerConfig: defaults, validation naming the field, dict/YAML loading, presets."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from asv_learner.config import REMOVED_FIELDS, ConfigError, LearnerConfig
from asv_learner.lstd import Averaging


def test_defaults__paper_values() -> None:
    c = LearnerConfig()
    assert c.gamma == 1.0
    assert c.ridge == 1e-6 and c.exploration.std_fraction == 0.05
    assert c.averaging is Averaging.POOLED
    assert c.dpg_step == "paper"
    assert c.state_offset[2] == pytest.approx(8.4 - 2 * math.pi)
    assert len(c.state_offset) == len(c.state_scale) == 6


@pytest.mark.parametrize(
    "field, value",
    [
        ("gamma", 0.0),
        ("gamma", 1.01),
        ("ridge", -1e-9),
        ("exploration_decay", 1.5),
        ("exploration_decay", 0.0),
        ("state_scale", (1.0, 1.0, 1.0, 1.0, 1.0, 0.0)),
        ("state_scale", (1.0,) * 5),
        ("angle_states", (6,)),
    ],
)
def test_validation__bad_value__error_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=rf"^{field}"):
        LearnerConfig(**{field: value})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=rf"^{field}"):
        LearnerConfig.from_dict({field: list(value) if isinstance(value, tuple) else value})


@pytest.mark.parametrize("field", sorted(REMOVED_FIELDS))
def test_removed_field__refused_naming_its_replacement(field: str, tmp_path: Path) -> None:
    """The step of the former test-only update is the step rule's (experiment.StepRule)."""
    value = [0.0] * 14 if field.startswith("theta_") else 0.1
    replacement = {
        "learning_rate": "learner parameter learning_rate",
        "trust_region": "learner parameters step_rule",
        "max_relative_change": "learner parameter trust_region",
        "relative_change_floor": "learner parameter trust_region",
        "theta_lower": "THETA_LOWER",
        "theta_upper": "THETA_UPPER",
        "allow_mixed_theta_versions": "screening",
    }[field]
    with pytest.raises(ConfigError, match=rf"^{field}: no longer a field; use .*{replacement}"):
        LearnerConfig.from_dict({"ridge": 1e-4, field: value})
    path = tmp_path / "learner.yaml"
    path.write_text(yaml.safe_dump({field: value}))
    with pytest.raises(ConfigError, match=rf"^{field}: no longer a field.*learner.yaml"):
        LearnerConfig.from_yaml(path)
    with pytest.raises(TypeError):  # no such argument
        LearnerConfig(**{field: value})  # type: ignore[arg-type]


def test_dpg_step__the_direction_only__trust_region_refused_naming_step_rule() -> None:
    assert LearnerConfig(dpg_step="natural").dpg_step == "natural"
    message = r"^dpg_step: 'trust_region' is no longer a value; use the learner parameter step_rule"
    with pytest.raises(ConfigError, match=message):
        LearnerConfig.from_dict({"dpg_step": "trust_region"})
    with pytest.raises(ConfigError, match=r"^dpg_step: no longer a value; use .*step_rule"):
        LearnerConfig(dpg_step="trust_region")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"^dpg_step: must be one of \['paper', 'natural'\]"):
        LearnerConfig.from_dict({"dpg_step": "newton"})


def test_from_dict__types_unknown_keys_and_non_numbers() -> None:
    with pytest.raises(ConfigError, match=r"unknown field\(s\) \['learnin_rate'\]"):
        LearnerConfig.from_dict({"learnin_rate": 0.1})
    with pytest.raises(ConfigError, match=r"^angle_states\[0\]: expected an integer"):
        LearnerConfig.from_dict({"angle_states": [2.5]})
    with pytest.raises(ConfigError, match="^ridge: expected a number"):
        LearnerConfig.from_dict({"ridge": True})
    with pytest.raises(ConfigError, match="^gamma: expected a number"):
        LearnerConfig.from_dict({"gamma": "high"})
    with pytest.raises(ConfigError, match="^averaging: must be one of"):
        LearnerConfig.from_dict({"averaging": "mean"})
    with pytest.raises(ConfigError, match="^bootstrap_truncated"):
        LearnerConfig.from_dict({"bootstrap_truncated": "yes"})
    c = LearnerConfig.from_dict({"ridge": 1e-4, "averaging": "per_episode"})
    assert c.ridge == 1e-4 and c.averaging is Averaging.PER_EPISODE
    # the stack's loader: a string is no number, and an infinite offset no finite one
    with pytest.raises(ConfigError, match=r"^state_offset\[0\]: expected a number"):
        LearnerConfig.from_dict({"state_offset": ["-inf"] * 6})
    with pytest.raises(ConfigError, match=r"^state_offset\[0\]: must be finite"):
        LearnerConfig.from_dict({"state_offset": [-math.inf] * 6})


@pytest.mark.parametrize("field", ["episodes_per_update", "updates", "checkpoint_path"])
def test_orchestration_fields__not_in_the_core(field: str) -> None:
    """How a run is driven lives where it is used (experiment, estimator, learner node)."""
    with pytest.raises(ConfigError, match=rf"unknown field\(s\) \['{field}'\]"):
        LearnerConfig.from_dict({field: 1})


def test_direct_construction__accepts_lists_and_mode_names() -> None:
    c = LearnerConfig(state_scale=[1.0] * 6, averaging="per_episode")  # type: ignore[arg-type]
    assert c.state_scale == (1.0,) * 6 and c.averaging is Averaging.PER_EPISODE
    with pytest.raises(ConfigError, match="^averaging"):
        LearnerConfig(averaging="median")  # type: ignore[arg-type]


def test_round_trip__to_dict_from_dict() -> None:
    c = LearnerConfig(gamma=0.95, dpg_step="natural", averaging=Averaging.PER_EPISODE)
    assert LearnerConfig.from_dict(c.to_dict()) == c


def test_from_yaml__fields_over_the_defaults_and_errors(tmp_path: Path) -> None:
    good = tmp_path / "learner.yaml"
    scale = [25.0, 25.0, 3.0, 0.5, 0.5, 0.9]
    good.write_text(yaml.safe_dump({"gamma": 0.98, "state_scale": scale}))
    c = LearnerConfig.from_yaml(good)
    assert c.gamma == 0.98
    assert c.ridge == LearnerConfig().ridge
    assert c.state_scale[-1] == 0.9
    bad = tmp_path / "bad.yaml"
    bad.write_text("gamma: 2.0\n")
    with pytest.raises(ConfigError, match=r"^gamma: must be in \(0, 1\].*bad.yaml"):
        LearnerConfig.from_yaml(bad)
    broken = tmp_path / "broken.yaml"
    broken.write_text("gamma: [1.0\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        LearnerConfig.from_yaml(broken)
    with pytest.raises(ConfigError, match="cannot read"):
        LearnerConfig.from_yaml(tmp_path / "missing.yaml")


def test_from_yaml__a_preset_key_is_refused_with_where_presets_live(tmp_path: Path) -> None:
    # one preset system (the mission runner's YAML presets); the core has none of its own
    path = tmp_path / "learner.yaml"
    path.write_text(yaml.safe_dump({"preset": "quick", "gamma": 0.98}))
    with pytest.raises(ConfigError, match=r"^preset: .*--preset NAME.*learner.yaml"):
        LearnerConfig.from_yaml(path)
