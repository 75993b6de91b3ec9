"""Shared MPC fixtures: one solver build per test module (a build takes ~1 s)."""

from __future__ import annotations

import numpy as np
import pytest

from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.mpc_config import MpcConfig, SolverConfig, load_mpc_config
from asv_mpc_controller.policy import MpcPolicy
from asv_sim.simulator import Simulator


@pytest.fixture(scope="module")
def vessel():
    return load_vessel()


@pytest.fixture(scope="module")
def scenario(vessel):
    return Scenario(load_scenario_config(), vessel.radius)


@pytest.fixture(scope="module")
def mpc_config() -> MpcConfig:
    return load_mpc_config()


@pytest.fixture(scope="module")
def tight_config(mpc_config: MpcConfig) -> MpcConfig:
    """Tight tolerance for derivative checks."""
    import dataclasses

    return dataclasses.replace(
        mpc_config, solver=SolverConfig(tol=1e-10, acceptable_tol=1e-10, max_iter=300)
    )


@pytest.fixture(scope="module")
def policy(vessel, scenario, mpc_config):
    return MpcPolicy(vessel, scenario, mpc_config)


@pytest.fixture(scope="module")
def closed_loop_states(vessel, scenario, mpc_config):
    """States of the first 40 closed-loop steps at theta_0 (seed 0), every 10th kept."""
    pol = MpcPolicy(vessel, scenario, mpc_config, compute_sensitivity=False)
    sim = Simulator(vessel, scenario.config)
    state = sim.reset(seed=0)
    kept = []
    for k in range(40):
        if k % 10 == 0:
            kept.append(state.s.copy())
        out = pol.act(state.s)
        state = sim.step(out.force, out.alpha).state
    return kept


@pytest.fixture
def start(scenario: Scenario) -> np.ndarray:
    """The default initial state A (eta_0, nu_0)."""
    return np.r_[scenario.config.start_pose, scenario.config.start_velocity]
