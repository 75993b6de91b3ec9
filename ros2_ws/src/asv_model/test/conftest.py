"""Fixtures of the asv_model tests: the shipped vessels and the default scenario."""

from __future__ import annotations

import pytest

from asv_model.scenario import ScenarioConfig, load_scenario_config
from asv_model.vessel import PACKAGE_DIR, VesselConfig, load_vessel

CONFIG_DIR = PACKAGE_DIR / "config"


@pytest.fixture(scope="session")
def vessel() -> VesselConfig:
    return load_vessel()


@pytest.fixture(scope="session")
def cybership() -> VesselConfig:
    return load_vessel(CONFIG_DIR / "vessel_cybership2.yaml")


@pytest.fixture(scope="session")
def scenario_config() -> ScenarioConfig:
    return load_scenario_config()
