"""The shipped scenario against docs/design.md §2, recomputed from its own numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_model.scenario import Scenario

# docs/design.md §2, typed in from the design record (not read from the config)
DOCK = np.array([21.3, 23.3, 8.4])
HEADING = np.array([math.cos(8.4), math.sin(8.4)])
CONTROL = np.array([[0.0, 0.0], [10.0, 10.0], DOCK[:2] - 10.0 * HEADING, DOCK[:2]])
OBSTACLES = [((4.928, 7.673), 1.4), ((15.319, 7.669), 1.7), ((17.150, 17.196), 1.9)]
R0 = 1.0
A = np.array([[-0.51929, 0.85460], [0.51929, -0.85460], [0.85460, 0.51929], [-0.85460, -0.51929]])
B = np.array([12.8513, 16.1487, 30.8024, -15.3024])
D_SWITCH = 42.5


def _bezier(n: int = 20001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, tangent headings and arc lengths of the design's cubic Bezier, sampled densely."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    p0, p1, p2, p3 = CONTROL
    pts = (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3
    der = 3 * (1 - t) ** 2 * (p1 - p0) + 6 * (1 - t) * t * (p2 - p1) + 3 * t**2 * (p3 - p2)
    heading = np.arctan2(der[:, 1], der[:, 0])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return pts, heading, arc


def test_path__matches_spec_control_points_and_length(vessel, scenario_config):
    scenario = Scenario(scenario_config, vessel.radius)
    np.testing.assert_allclose(scenario.path.control_points, CONTROL, atol=1e-12)
    np.testing.assert_allclose(CONTROL[2], [26.4929, 14.7540], atol=1e-4)
    _, _, arc = _bezier()
    assert arc[-1] == pytest.approx(34.05, abs=0.01)
    assert scenario.path.length == pytest.approx(arc[-1], abs=1e-4)


def test_path__is_collision_free_with_clearance_ratio_1_15(vessel, scenario_config):
    scenario = Scenario(scenario_config, vessel.radius)
    pts, _, arc = _bezier()
    for n, (centre, radius) in enumerate(OBSTACLES):
        dist = np.linalg.norm(pts - np.array(centre), axis=1)
        ratio = dist / (radius + R0)
        assert ratio.min() == pytest.approx(1.15, abs=1e-3), f"obstacle {n}"
        where = arc[np.argmin(ratio)] / arc[-1]
        assert where == pytest.approx([0.25, 0.50, 0.72][n], abs=0.01)
        # the scenario's own obstacle constraints agree: g_n < 0 all along the path
        assert scenario.obstacle_constraints(pts[np.argmin(ratio)])[n] == pytest.approx(
            1 - 1.15**2, abs=3e-3
        )
    g = np.array([scenario.obstacle_constraints(p) for p in pts[::50]])
    assert np.all(g < 0)


def test_path_after_switch_point__lies_in_safe_region(vessel, scenario_config):
    scenario = Scenario(scenario_config, vessel.radius)
    pts, heading, arc = _bezier()
    err_psi = np.mod(heading - DOCK[2] + math.pi, 2 * math.pi) - math.pi
    dist_sq = np.sum((pts - DOCK[:2]) ** 2, axis=1) + err_psi**2
    first = int(np.argmax(dist_sq <= D_SWITCH))
    assert np.all(dist_sq[first:] <= D_SWITCH)  # once switched, the path stays in docking
    assert arc[first] == pytest.approx(27.2, abs=0.2)
    assert np.linalg.norm(pts[first] - DOCK[:2]) == pytest.approx(6.4, abs=0.1)
    after = pts[first:]
    assert np.all(after @ A.T <= B + 1e-9)
    assert all(scenario.in_safe_region(p) for p in after[::25])
    # and S is not trivially everything: 0.6 m to port of B is outside (quay face side)
    port = np.array([math.cos(DOCK[2] - math.pi / 2), math.sin(DOCK[2] - math.pi / 2)])
    assert not scenario.in_safe_region(DOCK[:2] + 0.6 * port)
    assert scenario.in_safe_region(DOCK[:2] + 0.4 * port)
