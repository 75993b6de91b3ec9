"""Acceptance at theta_0 (docs/design.md §4) for one disturbance seed (the benchmark runs 5)."""

from __future__ import annotations

import pytest

from asv_mpc_controller.closed_loop import run_episode
from asv_mpc_controller.policy import MpcPolicy
from asv_sim.simulator import Simulator


@pytest.mark.slow
def test_closed_loop__docks_at_theta0__seed_1(vessel, scenario, mpc_config):
    policy = MpcPolicy(vessel, scenario, mpc_config, compute_sensitivity=False)
    report = run_episode(policy, Simulator(vessel, scenario.config), seed=1)
    assert report.docked, report
    assert report.steps <= 600
    assert min(report.min_clearance) >= 1.0
    assert report.docking_steps_outside_s == 0
    assert report.solver_failures == 0
    assert report.terminal_speed <= scenario.config.dock_speed_tolerance
