"""Issue 14: a second vessel drops in. CyberShip II (f_max 2 N) docks on its scaled scenario
with the MPC's force constants derived from its f_max and theta_0 for the scenario's length
scale (ROS-free closed loop, one episode)."""

from __future__ import annotations

import numpy as np
import pytest

from asv_common.config_io import config_path
from asv_model.scenario import PACKAGE_DIR as MODEL_DIR
from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.closed_loop import run_episode
from asv_mpc_controller.policy import MpcPolicy
from asv_mpc_controller.theta import THETA, THETA_0, theta_0_for_length_scale
from asv_sim.simulator import Simulator

LENGTH_SCALE = 1.255 / 7.62  # scenario_cybership2.yaml: CyberShip II's length / the default's


def test_theta_0_for_length_scale__scales_theta_l_only():
    theta = theta_0_for_length_scale(LENGTH_SCALE)
    sl = THETA.slices()["theta_l"]
    np.testing.assert_allclose(theta[sl], THETA_0[sl] / LENGTH_SCALE)
    rest = np.ones(THETA.size, dtype=bool)
    rest[sl] = False
    assert np.array_equal(theta[rest], THETA_0[rest])
    assert np.array_equal(theta_0_for_length_scale(1.0), THETA_0)
    with pytest.raises(ValueError, match="length_scale"):
        theta_0_for_length_scale(0.0)


@pytest.mark.slow
def test_cybership2__docks_inside_s_on_its_scaled_scenario(mpc_config):
    vessel = load_vessel(config_path(MODEL_DIR, "vessel_cybership2.yaml"))
    config = load_scenario_config(config_path(MODEL_DIR, "scenario_cybership2.yaml"))
    scenario = Scenario(config, vessel.radius)
    theta = theta_0_for_length_scale(LENGTH_SCALE)
    policy = MpcPolicy(vessel, scenario, mpc_config, theta=theta, compute_sensitivity=False)
    report = run_episode(policy, Simulator(vessel, config), seed=0)
    assert report.docked, report
    assert scenario.in_safe_region(report.trajectory[-1])
    assert report.docking_steps_outside_s == 0
    assert min(report.min_clearance) >= 1.0  # no step inside r_n + r0
    assert report.solver_failures <= 0.05 * report.steps, report.solver_failures
    assert report.terminal_speed <= config.dock_speed_tolerance
