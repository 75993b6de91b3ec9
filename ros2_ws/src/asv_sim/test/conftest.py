"""Fixtures of the asv_sim tests: shipped vessels and scenarios, and a noise-free scenario."""

from __future__ import annotations

import dataclasses

import pytest

from asv_model.scenario import DisturbanceConfig, ScenarioConfig, load_scenario_config
from asv_model.vessel import PACKAGE_DIR as MODEL_DIR
from asv_model.vessel import VesselConfig, load_vessel

CONFIG_DIR = MODEL_DIR / "config"


@pytest.fixture(scope="session")
def vessel() -> VesselConfig:
    return load_vessel()


@pytest.fixture(scope="session")
def cybership() -> VesselConfig:
    return load_vessel(CONFIG_DIR / "vessel_cybership2.yaml")


@pytest.fixture(scope="session")
def scenario_config() -> ScenarioConfig:
    return load_scenario_config()


@pytest.fixture(scope="session")
def quiet_config(scenario_config: ScenarioConfig) -> ScenarioConfig:
    """The default scenario without disturbance and with a long step cap."""
    return dataclasses.replace(
        scenario_config, disturbance=DisturbanceConfig(variance=0.0), step_cap=5000
    )
