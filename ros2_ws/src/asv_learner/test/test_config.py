"""LearnerConfig: defaults, validation naming the field, dict/YAML loading, presets."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from asv_learner.config import THETA_NAMES, ConfigError, LearnerConfig
from asv_learner.lstd import Averaging
from asv_mpc_controller.theta import THETA, THETA_LOWER, THETA_UPPER


def test_defaults__paper_values_and_spec_bounds() -> None:
    c = LearnerConfig()
    assert c.gamma == 1.0
    assert c.ridge == 1e-6 and c.exploration.std_fraction == 0.05
    assert c.averaging is Averaging.POOLED
    assert len(c.theta_lower) == len(c.theta_upper) == len(THETA_NAMES) == 14
    d = THETA_NAMES.index("theta_d")
    assert c.theta_lower[d] > 0.0
    for i, name in enumerate(THETA_NAMES):
        if name.startswith("theta_a"):
            assert c.theta_lower[i] < 0.0 < c.theta_upper[i]  # a model force: either sign
        else:
            assert c.theta_lower[i] >= 0.0  # weights, theta_g
    # the defaults are the controller's admissible box: every projected theta is accepted
    assert c.theta_lower == tuple(THETA_LOWER) and c.theta_upper == tuple(THETA_UPPER)
    assert THETA_NAMES == tuple(THETA.labels())
    assert c.state_offset[2] == pytest.approx(8.4 - 2 * math.pi)
    assert len(c.state_offset) == len(c.state_scale) == 6


@pytest.mark.parametrize(
    "field, value",
    [
        ("learning_rate", 0.0),
        ("learning_rate", -1e-3),
        ("gamma", 0.0),
        ("gamma", 1.01),
        ("ridge", -1e-9),
        ("trust_region", -1.0),
        ("max_relative_change", -0.1),
        ("exploration_decay", 1.5),
        ("exploration_decay", 0.0),
        ("state_scale", (1.0, 1.0, 1.0, 1.0, 1.0, 0.0)),
        ("state_scale", (1.0,) * 5),
        ("relative_change_floor", 0.0),
        ("angle_states", (6,)),
    ],
)
def test_validation__bad_value__error_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ConfigError, match=rf"^{field}"):
        LearnerConfig(**{field: value})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=rf"^{field}"):
        LearnerConfig.from_dict({field: list(value) if isinstance(value, tuple) else value})


def test_validation__bounds() -> None:
    d = THETA_NAMES.index("theta_d")
    lower = list(LearnerConfig().theta_lower)
    lower[d] = 0.0
    with pytest.raises(ConfigError, match=rf"^theta_lower\[{d}\].*theta_d"):
        LearnerConfig(theta_lower=tuple(lower))
    with pytest.raises(ConfigError, match=r"^theta_lower: must have 14"):
        LearnerConfig(theta_lower=(0.0,) * 13)
    upper = list(LearnerConfig().theta_upper)
    upper[0] = -1.0
    with pytest.raises(ConfigError, match=r"^theta_upper\[0\]"):
        LearnerConfig(theta_upper=tuple(upper))
    g = THETA_NAMES.index("theta_g")
    upper = list(LearnerConfig().theta_upper)
    upper[g] = math.inf  # wider than the controller accepts
    with pytest.raises(ConfigError, match=rf"^theta_upper\[{g}\].*controller"):
        LearnerConfig(theta_upper=tuple(upper))
    narrow = list(LearnerConfig().theta_upper)
    narrow[g] = 0.8
    assert LearnerConfig(theta_upper=tuple(narrow)).theta_upper[g] == 0.8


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
    c = LearnerConfig.from_dict({"ridge": 1e-4, "averaging": "per_episode", "trust_region": None})
    assert c.ridge == 1e-4 and c.averaging is Averaging.PER_EPISODE
    assert c.trust_region is None
    # the stack's loader: a string is no number, and an infinite bound no finite one
    with pytest.raises(ConfigError, match=r"^theta_lower\[0\]: expected a number"):
        LearnerConfig.from_dict({"theta_lower": ["-inf"] * 14})
    with pytest.raises(ConfigError, match=r"^theta_lower\[0\]: must be finite"):
        LearnerConfig.from_dict({"theta_lower": [-math.inf] * 14})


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
    c = LearnerConfig(learning_rate=0.05, trust_region=0.3, averaging=Averaging.PER_EPISODE)
    assert LearnerConfig.from_dict(c.to_dict()) == c


def test_from_yaml__fields_over_the_defaults_and_errors(tmp_path: Path) -> None:
    good = tmp_path / "learner.yaml"
    upper = [float(v) for v in THETA_UPPER[:-1]] + [0.9]
    good.write_text(yaml.safe_dump({"learning_rate": 0.02, "theta_upper": upper}))
    c = LearnerConfig.from_yaml(good)
    assert c.learning_rate == 0.02
    assert c.ridge == LearnerConfig().ridge
    assert c.theta_upper[-1] == 0.9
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
    path.write_text(yaml.safe_dump({"preset": "quick", "learning_rate": 0.02}))
    with pytest.raises(ConfigError, match=r"^preset: .*--preset NAME.*learner.yaml"):
        LearnerConfig.from_yaml(path)
