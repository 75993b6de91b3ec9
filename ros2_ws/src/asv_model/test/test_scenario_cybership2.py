"""config/scenario_cybership2.yaml is the default scenario scaled to CyberShip II, as its
header says: recomputed here from the default scenario and the two vessel files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_common.config_io import config_path
from asv_model.scenario import PACKAGE_DIR, Scenario, load_scenario_config
from asv_model.stage_cost import StageCost

K = 1.255 / 7.62  # CyberShip II's length over the default vessel's
FROUDE = math.sqrt(K)


@pytest.fixture(scope="module")
def pair(vessel, cybership):
    """(default scenario on the default vessel, CyberShip II scenario on CyberShip II)."""
    default = Scenario(load_scenario_config(), vessel.radius)
    cs2_config = load_scenario_config(config_path(PACKAGE_DIR, "scenario_cybership2.yaml"))
    cs2 = Scenario(cs2_config, cybership.radius)
    return default, cs2


def test_lengths_and_speeds__scaled_by_k_and_sqrt_k(pair):
    default, cs2 = pair
    d, c = default.config, cs2.config
    np.testing.assert_allclose(cs2.path.control_points, K * default.path.control_points, atol=2e-5)
    np.testing.assert_allclose(cs2.dock_pose, default.dock_pose * [K, K, 1.0], atol=1e-5)
    np.testing.assert_allclose(c.start_pose, d.start_pose)
    np.testing.assert_allclose(cs2.safe_region_a, default.safe_region_a)
    np.testing.assert_allclose(cs2.safe_region_b, K * default.safe_region_b, atol=1e-5)
    assert c.projection_window == pytest.approx(K * d.projection_window, abs=1e-5)
    assert c.dt == d.dt
    assert c.reference_speed == pytest.approx(FROUDE * d.reference_speed, abs=1e-5)
    np.testing.assert_allclose(c.start_velocity, FROUDE * np.array(d.start_velocity), atol=1e-5)
    assert c.dock_speed_tolerance == pytest.approx(FROUDE * d.dock_speed_tolerance, abs=1e-6)
    # m^2 + rad^2: between the default's relative position (0.5 K^2) and heading (0.5) parts
    assert K**2 * d.dock_tolerance < c.dock_tolerance < d.dock_tolerance
    np.testing.assert_allclose(cs2.obstacle_radii, K * default.obstacle_radii, atol=1e-4)
    assert c.disturbance.variance == pytest.approx(d.disturbance.variance * (2.0 / 200.0) ** 2)


def _arc_fractions(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, float]:
    """Clearance ratios along the path (points x obstacles), where each is smallest (as a
    fraction of the path's length), and the fraction at which docking mode starts."""
    path = scenario.path
    ratios = np.array([scenario.clearance_ratios(p) for p in path.points])
    tangent = np.gradient(path.points, axis=0)
    eta = np.c_[path.points, np.arctan2(tangent[:, 1], tangent[:, 0])]
    docking = np.array([scenario.is_docking(e) for e in eta])
    first = int(np.argmax(docking))
    assert np.all(docking[first:])  # once switched, the path stays in docking mode
    n = len(path.points) - 1
    return ratios, np.argmin(ratios, axis=0) / n, first / n


def test_obstacles_and_switch__same_clearance_and_switch_point_as_the_default(pair):
    default, cs2 = pair
    d_ratios, _, d_switch = _arc_fractions(default)
    c_ratios, c_where, c_switch = _arc_fractions(cs2)
    np.testing.assert_allclose(c_ratios.min(axis=0), d_ratios.min(axis=0), atol=2e-3)  # 1.15
    np.testing.assert_allclose(c_where, [0.20, 0.41, 0.63], atol=0.01)  # default 0.25/0.5/0.72
    assert c_switch == pytest.approx(d_switch, abs=0.005)
    # the path after the switch lies in S, and the dock is clear of every obstacle
    after = cs2.path.points[int(c_switch * (len(cs2.path.points) - 1)) :]
    assert all(cs2.in_safe_region(p) for p in after[::25])
    assert cs2.clearance_ratios(cs2.dock_pose).min() > 1.15


def test_singularity_penalty__as_on_the_default_vessel(vessel, cybership, pair):
    default, cs2 = pair
    xi_default, xi_cs2 = StageCost(vessel, default), StageCost(cybership, cs2)
    for az in [(0.0, 0.0), (0.5, -0.5), (1.2, 1.0), (-1.0, 2.0), (1.57, 2.06)]:
        alpha = np.array([math.pi / 2, *az])
        assert xi_cs2.singularity(alpha) == pytest.approx(xi_default.singularity(alpha), rel=0.07)
