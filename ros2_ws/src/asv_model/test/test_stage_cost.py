"""Stage cost L (eq. rl cost) at points whose value is worked out by hand here."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from asv_model.scenario import Scenario, StageCostConfig
from asv_model.stage_cost import Mode, StageCost

PSI_D = 8.4 - 2 * math.pi  # dock heading, wrapped
PORT = np.array([math.sin(PSI_D), -math.cos(PSI_D)])  # (cos(psi - pi/2), sin(psi - pi/2))
XI_STRAIGHT = 1.0 / (1e-3 + (-1.4) ** 2)  # alpha = (pi/2, 0, 0): det T = -0.7 - 0.7 = -1.4


def _cost(vessel, scenario_config, **stage_cost) -> StageCost:
    cfg = dataclasses.replace(scenario_config, stage_cost=StageCostConfig(**stage_cost))
    return StageCost(vessel, Scenario(cfg, vessel.radius))


def _xi_by_hand(a2: float, a3: float) -> float:
    """det T for alpha = (pi/2, a2, a3), cofactor expansion along column 1; W = I."""
    t12, t13 = math.cos(a2), math.cos(a3)
    t32 = -3.5 * math.sin(a2) - 0.7 * math.cos(a2)
    t33 = -3.5 * math.sin(a3) + 0.7 * math.cos(a3)
    det = -1.0 * (t12 * t33 - t13 * t32) + 3.5 * (t12 * math.sin(a3) - t13 * math.sin(a2))
    return 1.0 / (1e-3 + det**2)  # det(T T^T) = det(T)^2


def test_path_mode__near_obstacle(vessel, scenario_config):
    cost = _cost(vessel, scenario_config)
    s = np.array([4.928 + 1.2, 7.673, 0.0, 0.3, 0.0, 0.0])
    b = cost(s, [10.0, 20.0, 20.0], [math.pi / 2, 0.0, 0.0], reference=[6.0, 7.0])
    l_hand = 0.128**2 + 0.673**2
    o_hand = 5.0 * ((1.0 - 1.2**2 / 2.4**2) + 1.0)  # only obstacle 1 is within its d_s zone
    assert b.mode is Mode.PATH_FOLLOWING
    assert b.path_error == pytest.approx(l_hand, abs=1e-12)
    assert b.obstacle == pytest.approx(o_hand, abs=1e-12)
    assert b.singularity == pytest.approx(XI_STRAIGHT, rel=1e-12)
    assert b.docking == b.region == b.terminal == 0.0
    assert b.total == pytest.approx(l_hand + 8.75 + 1 / 1.961, abs=1e-12)


@pytest.mark.parametrize("psi", [PSI_D + 0.5, 8.4 + 0.5, 8.4 + 0.5 - 4 * math.pi])
def test_docking_mode__inside_region_wraps_heading(vessel, scenario_config, psi):
    cost = _cost(vessel, scenario_config)
    s = np.array([22.3, 22.3, psi, 0.1, 0.0, 0.02])
    b = cost(s, [50.0, 100.0, 0.0], [math.pi / 2, 0.4, -0.6], reference=[0.0, 0.0])
    h_hand = (1.0 + 1.0 + 0.25) + (0.01 + 0.0004) + (0.5**2 + 0.5**2)
    assert b.mode is Mode.DOCKING
    assert b.docking == pytest.approx(h_hand, abs=1e-12)
    assert b.region == 0.0 and b.path_error == 0.0 and b.obstacle == 0.0
    assert b.singularity == pytest.approx(_xi_by_hand(0.4, -0.6), rel=1e-12)
    assert b.total == pytest.approx(h_hand + _xi_by_hand(0.4, -0.6), abs=1e-12)


def test_docking_mode__outside_region_pays_kappa(vessel, scenario_config):
    cost = _cost(vessel, scenario_config)
    p = np.array([21.3, 23.3]) + 0.6 * PORT  # past the quay-side limit (0.5 m to port)
    s = np.array([p[0], p[1], PSI_D, 0.0, 0.0, 0.0])
    b = cost(s, [0.0, 0.0, 0.0], [math.pi / 2, 0.0, 0.0], reference=[0.0, 0.0])
    assert b.mode is Mode.DOCKING
    assert b.docking == pytest.approx(0.36, abs=1e-12)
    assert b.region == 10.0
    assert b.total == pytest.approx(0.36 + 10.0 + XI_STRAIGHT, abs=1e-12)


def test_docking_options__continuous_switch_and_newton_forces(vessel, scenario_config):
    s = np.array([22.3, 22.3, PSI_D + 0.5, 0.1, 0.0, 0.02])
    args = ([50.0, 100.0, 0.0], [math.pi / 2, 0.0, 0.0], [0.0, 0.0])
    cont = _cost(vessel, scenario_config, continuous_switch=True)(s, *args)
    assert cont.switch_offset == -42.5
    assert cont.total == pytest.approx(2.25 + 0.0104 + 0.5 - 42.5 + XI_STRAIGHT, abs=1e-12)
    newton = _cost(vessel, scenario_config, force_units="newton")(s, *args)
    assert newton.docking == pytest.approx(2.25 + 0.0104 + 50.0**2 + 100.0**2, abs=1e-9)


def test_mode__switches_at_d_with_wrapped_heading(vessel, scenario_config):
    cost = _cost(vessel, scenario_config)
    for dist_sq, mode in [(42.49, Mode.DOCKING), (42.51, Mode.PATH_FOLLOWING)]:
        s = np.array([21.3 + math.sqrt(dist_sq - 0.25), 23.3, 8.4 + 0.5, 0, 0, 0])
        assert cost.mode(s) is mode
        b = cost(s, [0.0, 0.0, 0.0], [math.pi / 2, 0.0, 0.0], reference=s[:2])
        assert b.mode is mode
        if mode is Mode.PATH_FOLLOWING:
            assert b.total == pytest.approx(XI_STRAIGHT, abs=1e-12)  # on the reference, far
        else:  # h = ||eta - eta_d||^2 exactly at this point (nu = 0, f = 0)
            assert b.docking == pytest.approx(dist_sq, abs=1e-9)


def test_singularity__is_large_at_the_singular_configuration(vessel, scenario_config):
    cost = _cost(vessel, scenario_config)
    assert cost.singularity([math.pi / 2, -math.pi / 2, math.pi / 2]) == pytest.approx(1000.0)
