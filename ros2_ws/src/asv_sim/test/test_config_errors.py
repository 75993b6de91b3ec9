"""Malformed vessel / scenario / simulator YAML raises ConfigError naming the field."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from asv_common.config_io import ConfigError
from asv_model.scenario import load_scenario_config
from asv_model.vessel import PACKAGE_DIR as MODEL_DIR
from asv_model.vessel import load_vessel
from asv_sim.sim_config import SimulatorConfig, load_simulator_config

CONFIG_DIR = MODEL_DIR / "config"


def _write(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _vessel_data() -> dict:
    return yaml.safe_load((CONFIG_DIR / "vessel_default.yaml").read_text())


def _drop(data: dict, key: str) -> dict:
    data.pop(key)
    return data


VESSEL_CASES = {
    "missing": (lambda d: _drop(d, "radius"), "radius"),
    "wrong type": (lambda d: {**d, "mass": "heavy"}, "mass"),
    "wrong length": (
        lambda d: {**d, "mass_matrix_nondim": [[1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]},
        "mass_matrix_nondim[0]",
    ),
    "unknown": (lambda d: {**d, "draught": 2.0}, "draught"),
    "nested": (
        lambda d: {**d, "thrusters": [{**d["thrusters"][0], "kind": "jet"}]},
        "thrusters[0].kind",
    ),
}


@pytest.mark.parametrize("case", sorted(VESSEL_CASES))
def test_vessel_yaml__malformed_names_the_field(tmp_path, case):
    mutate, field = VESSEL_CASES[case]
    path = _write(tmp_path, mutate(_vessel_data()))
    with pytest.raises(ConfigError) as exc:
        load_vessel(path)
    assert field in str(exc.value) and str(path) in str(exc.value)


SCENARIO_CASES = {
    "wrong length": ({"start_pose": [0.0, 0.0]}, "start_pose"),
    "wrong type": ({"step_cap": 1.5}, "step_cap"),
    "unknown": ({"wind": 3.0}, "wind"),
    "nested unknown": ({"stage_cost": {"kappa": 3.0}}, "kappa"),
    "bad literal": ({"termination": "never"}, "termination"),
    "invalid value": ({"dt": -0.5}, "dt"),
    "weights per obstacle": ({"stage_cost": {"obstacle_weights": [1.0]}}, "obstacle_weights"),
    "missing subfield": ({"obstacles": [{"center": [1.0, 2.0]}]}, "radius"),
}


@pytest.mark.parametrize("case", sorted(SCENARIO_CASES))
def test_scenario_yaml__malformed_names_the_field(tmp_path, case):
    data, field = SCENARIO_CASES[case]
    with pytest.raises(ConfigError, match=field):
        load_scenario_config(_write(tmp_path, data))


def test_shipped_configs__load():
    for name in ("scenario_default.yaml", "scenario_current.yaml"):
        assert load_scenario_config(CONFIG_DIR / name).dt == 0.5
    assert load_scenario_config(CONFIG_DIR / "scenario_current.yaml").disturbance.bias_frame == (
        "ned"
    )


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"mode": "fast"}, "mode"),
        ({"substeps": 0}, "substeps"),
        ({"watchdog_timeout": 0.0}, "watchdog_timeout"),
        ({"qos_depth": 10}, "qos_depth"),
        ({"state_topic": ""}, "state_topic"),
        ({"seed": -1}, "seed"),
        ({"time_scale": "2"}, "time_scale"),
    ],
)
def test_simulator_config__invalid_names_the_field(tmp_path, data, field):
    with pytest.raises(ConfigError, match=field):
        load_simulator_config(_write(tmp_path, data))


def test_simulator_config__defaults_and_yaml(tmp_path):
    assert SimulatorConfig().watchdog_timeout == pytest.approx(1.5 * 0.5)
    cfg = load_simulator_config(_write(tmp_path, {"mode": "realtime", "substeps": 2}))
    assert (cfg.mode, cfg.substeps, cfg.qos_depth) == ("realtime", 2, 100)


def test_load_yaml__vessel_file_missing_fields__names_the_file_and_the_fields(tmp_path: Path):
    vessel = _vessel_data()
    for key in ("name", "radius", "thrusters"):
        del vessel[key]
    path = tmp_path / "bad_vessel.yaml"
    path.write_text(yaml.safe_dump(vessel))
    with pytest.raises(ConfigError) as exc:
        load_vessel(path)
    assert str(exc.value) == (
        f"{path}: VesselConfig: missing required field(s) ['name', 'radius', 'thrusters']"
    )
