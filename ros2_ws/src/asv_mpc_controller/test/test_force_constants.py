"""The MPC's force constants derive from the vessel (issue 14): fractions of f_max in MpcConfig,
resolved per vessel; the default vessel gets exactly the former newton constants."""

from __future__ import annotations

import dataclasses

import pytest

from asv_common.config_io import ConfigError, config_path, to_mapping
from asv_model.vessel import PACKAGE_DIR as MODEL_DIR
from asv_model.vessel import load_vessel
from asv_mpc_controller.mpc_config import (
    RETIRED_FIELDS,
    MpcConfig,
    force_constants,
    load_mpc_config,
    mpc_config_from_mapping,
)


def test_default_vessel__constants_equal_the_former_literals_exactly(vessel, mpc_config):
    forces = force_constants(mpc_config, vessel)
    # the literals of MpcConfig before issue 14 (N): == on purpose, the NLP must not change
    assert forces.force_scale == 100.0
    assert forces.direction_epsilon[1:] == (5.0, 5.0)  # the two azimuths
    assert forces.sector_epsilon[1:] == (1.0, 1.0)
    assert forces.initial_guess_force == (0.0, 50.0, 50.0)
    # and the derived quantity the NLP uses: the sector epsilon in scaled units
    assert forces.sector_epsilon[1] / forces.force_scale == 1.0 / 100.0


def test_cybership2__constants_scale_with_its_thrust(mpc_config):
    cs2 = load_vessel(config_path(MODEL_DIR, "vessel_cybership2.yaml"))
    forces = force_constants(mpc_config, cs2)
    assert forces.characteristic_force == 2.0
    assert forces.force_scale == pytest.approx(1.0)
    assert forces.direction_epsilon[1:] == pytest.approx((0.05, 0.05))
    assert forces.sector_epsilon[1:] == pytest.approx((0.01, 0.01))
    assert forces.initial_guess_force == pytest.approx((0.0, 0.5, 0.5))


def test_shipped_yaml__equals_the_dataclass_defaults():
    assert load_mpc_config() == MpcConfig()


@pytest.mark.parametrize("name", sorted(RETIRED_FIELDS))
def test_retired_newton_field__refused_naming_its_replacement(tmp_path, name):
    path = tmp_path / "mpc.yaml"
    path.write_text(f"horizon: 60\n{name}: 1.0\n")
    with pytest.raises(ConfigError) as err:
        load_mpc_config(path)
    message = str(err.value)
    assert str(path) in message and name in message
    assert f"{name}_fraction" in message


def test_initial_guess__one_fraction_per_thruster(vessel):
    cfg = dataclasses.replace(MpcConfig(), initial_guess_force_fraction=(0.0, 0.25))
    with pytest.raises(ConfigError, match="initial_guess_force_fraction.*one fraction"):
        force_constants(cfg, vessel)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("force_scale_fraction", 0.0),
        ("direction_epsilon_fraction", -0.1),
        ("sector_epsilon_fraction", 0.0),
        ("initial_guess_force_fraction", (0.0, 1.5, 0.25)),
    ],
)
def test_fractions__validated(field, value):
    with pytest.raises(ConfigError, match=field):
        MpcConfig(**{field: value})


def test_removed_solver_option__refused_saying_why(mpc_config):
    data = to_mapping(mpc_config)
    assert mpc_config_from_mapping(data) == mpc_config
    data["solver"]["fast_path"] = True
    with pytest.raises(ConfigError, match=r"solver\.fast_path: no longer an option: .*IPOPT"):
        mpc_config_from_mapping(data)
