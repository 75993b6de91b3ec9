"""Fixtures of the asv_sim tests: shipped vessels and scenarios, and a noise-free scenario."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from asv_sim.scenario import DisturbanceConfig, ScenarioConfig, load_scenario_config
from asv_sim.vessel import VesselConfig, load_vessel

CONFIG_DIR = Path(__file__).resolve().parents[1] / "asv_sim" / "config"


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
