"""The MPC's pieces one by one (mpc_model, mpc_cost, mpc_constraints) against hand computations."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from asv_model.dynamics import polar_to_cartesian
from asv_mpc_controller.exploration import project_action
from asv_mpc_controller.mpc_config import force_constants
from asv_mpc_controller.mpc_constraints import MpcConstraints
from asv_mpc_controller.mpc_cost import MpcCost
from asv_mpc_controller.mpc_model import PredictionModel
from asv_mpc_controller.nlp import MpcNlp
from asv_mpc_controller.theta import THETA, THETA_0


def _model(vessel, scenario, config) -> PredictionModel:
    return PredictionModel(vessel, config, force_constants(config, vessel), scenario.config.dt)


def _num(expr, *pairs) -> np.ndarray:
    """Evaluate an SX expression with symbols replaced by numbers."""
    syms = [s for s, _ in pairs]
    return np.array(ca.Function("e", syms, [expr])(*[v for _, v in pairs])).ravel()


def _theta_sym() -> tuple[ca.SX, dict[str, ca.SX]]:
    t = ca.SX.sym("t", THETA.size)
    return t, {name: t[sl] for name, sl in THETA.slices().items()}


def test_actuation__polar_and_cartesian_give_the_hand_computed_tau(vessel, scenario, mpc_config):
    force = np.array([40.0, 120.0, 90.0])
    alpha = np.array([vessel.thrusters[0].alpha, -1.2, 1.9])
    # tau = sum_i f_i [cos a_i, sin a_i, lx_i sin a_i - ly_i cos a_i] (eq. T(alpha))
    tau_hand = np.zeros(3)
    for t, f, a in zip(vessel.thrusters, force, alpha, strict=True):
        tau_hand += f * np.array(
            [math.cos(a), math.sin(a), t.lx * math.sin(a) - t.ly * math.cos(a)]
        )
    for coords in ("cartesian", "polar"):
        config = dataclasses.replace(mpc_config, action_coordinates=coords)
        model = _model(vessel, scenario, config)
        scale = model.forces.force_scale
        if coords == "cartesian":
            u_val = polar_to_cartesian(vessel, force, alpha) / scale
        else:
            az = [alpha[j] for j in vessel.azimuth_indices]
            u_val = np.r_[force / scale, az]
        u = ca.SX.sym("u", model.n_u)
        tau, _ = model.actuation(u)
        np.testing.assert_allclose(_num(tau, (u, u_val)), tau_hand, rtol=1e-12, atol=1e-9)


def test_next_state__theta_a_acts_as_a_constant_force(vessel, scenario, mpc_config):
    model = _model(vessel, scenario, mpc_config)
    s = ca.SX.sym("s", 6)
    tau = ca.SX.sym("tau", 3)
    theta_a = ca.SX.sym("a", 3)
    step = model.next_state(s, tau, theta_a)
    s0 = np.array([1.0, 2.0, 0.3, 0.5, -0.1, 0.02])
    a = np.array([10.0, -5.0, 2.0])
    np.testing.assert_allclose(
        _num(step, (s, s0), (tau, np.zeros(3)), (theta_a, a)),
        _num(step, (s, s0), (tau, a), (theta_a, np.zeros(3))),
        rtol=0,
        atol=1e-14,
    )


def test_path_following__weighted_squared_distance(vessel, scenario, mpc_config):
    cost = MpcCost(scenario, mpc_config, _model(vessel, scenario, mpc_config))
    t, theta = _theta_sym()
    pos, ref = ca.SX.sym("p", 2), ca.SX.sym("r", 2)
    theta_val = np.array(THETA_0, dtype=float)
    theta_val[THETA.slices()["theta_l"]] = [2.0, 3.0]  # Theta_l = diag(4, 9)
    got = _num(
        cost.path_following(theta, pos, ref), (t, theta_val), (pos, [4.0, 1.0]), (ref, [1.0, 3.0])
    )
    assert got[0] == pytest.approx(4.0 * 9.0 + 9.0 * 4.0)


def test_pose_error__heading_enters_as_two_one_minus_cos(vessel, scenario, mpc_config):
    cost = MpcCost(scenario, mpc_config, _model(vessel, scenario, mpc_config))
    eta = ca.SX.sym("eta", 3)
    dock = np.asarray(scenario.dock_pose, dtype=float)
    weights = ca.DM([1.0, 2.0, 3.0])
    for dpsi, expected_heading in (
        (0.0, 0.0),
        (math.pi, 4.0),
        (2 * math.pi, 0.0),
        (0.5, 2 * (1 - math.cos(0.5))),
    ):
        value = _num(cost.pose_error_sq(eta, weights), (eta, dock + [1.0, -2.0, dpsi]))[0]
        assert value == pytest.approx(1.0 + 2.0 * 4.0 + 3.0 * expected_heading, abs=1e-12)


def test_docking_region_penalty__zero_inside_s_squared_violation_outside(
    vessel, scenario, mpc_config
):
    cost = MpcCost(scenario, mpc_config, _model(vessel, scenario, mpc_config))
    t, theta = _theta_sym()
    theta_val = np.array(THETA_0, dtype=float)
    kappa = float(theta_val[THETA.slices()["theta_kappa"]][0])
    pos = ca.SX.sym("p", 2)
    penalty = cost.docking_region_penalty(theta, pos)
    dock = np.asarray(scenario.dock_pose[:2], dtype=float)
    a, b = scenario.safe_region_a, scenario.safe_region_b
    assert np.all(a @ dock - b <= 0), "the dock lies in S"
    assert _num(penalty, (t, theta_val), (pos, dock))[0] == 0.0
    # 1.5 m out through the first half-plane's boundary, along its unit normal
    normal = a[0] / np.linalg.norm(a[0])
    outside = dock + normal * ((b[0] - a[0] @ dock) / np.linalg.norm(a[0]) + 1.5)
    violation = np.maximum(0.0, a @ outside - b)
    got = _num(penalty, (t, theta_val), (pos, outside))[0]
    assert got == pytest.approx(kappa * float(violation @ violation), rel=1e-12)
    assert violation[0] == pytest.approx(1.5 * np.linalg.norm(a[0]), rel=1e-12)


def test_obstacle_g__zero_on_the_safety_circle_one_at_the_centre(vessel, scenario, mpc_config):
    constraints = MpcConstraints(scenario, _model(vessel, scenario, mpc_config))
    pos = ca.SX.sym("p", 2)
    g = constraints.obstacle_g(pos)
    for n, (centre, radius) in enumerate(
        zip(scenario.obstacle_centers, scenario.obstacle_radii, strict=True)
    ):
        r = radius + scenario.vessel_radius
        assert _num(g, (pos, centre))[n] == pytest.approx(1.0)
        on_circle = centre + r * np.array([math.cos(0.7), math.sin(0.7)])
        assert _num(g, (pos, on_circle))[n] == pytest.approx(0.0, abs=1e-12)


def test_thruster_limits__disc_and_forbidden_sector(vessel, scenario, mpc_config):
    model = _model(vessel, scenario, mpc_config)
    constraints = MpcConstraints(scenario, model)
    u = ca.SX.sym("u", model.n_u)
    constraints.thruster_limits(u)
    g, lbg, ubg = constraints.stacked()
    assert g.numel() == 2 * len(vessel.azimuth_indices) == len(ubg)
    scale = model.forces.force_scale
    j = vessel.azimuth_indices[0]
    t = vessel.thrusters[j]
    for direction, inside_sector in (
        (t.forbidden_direction, True),
        (t.forbidden_direction + math.pi, False),
    ):
        force = np.zeros(vessel.n_thrusters)
        alpha = np.array([th.alpha if th.kind == "tunnel" else 0.0 for th in vessel.thrusters])
        force[j], alpha[j] = t.f_max, direction
        values = _num(g, (u, polar_to_cartesian(vessel, force, alpha) / scale))
        assert values[0] == pytest.approx(ubg[0], rel=1e-12), (
            "||f|| = f_max sits on the disc's bound"
        )
        assert bool(values[1] > ubg[1]) is inside_sector


def test_thruster_limits__the_smoothed_sector_admits_a_superset_within_eps(
    vessel, scenario, mpc_config
):
    """The sector constraint smooths ||f|| from above (sqrt(||f||^2 + eps^2)), so the MPC admits
    every direction the simulator applies and more: all directions below eps cot(h) (h the
    wedge's half-angle; 5.7 N), less and less beyond. What it admits outside is moved by the
    simulator's projection (``project_action``, the angle clipped by ``wrap_azimuth``) by at
    most 2 eps cot(h) sin(h / 2) = eps cos(h) / cos(h / 2) < eps (1 N; measured in the closed
    loop at theta_0: up to 0.58 N, in ~30 % of the steps, docs/learning.md issue 24). A subset
    (smoothing from below) docks worse: J 848 -> 1351, 43 docking steps outside S (docs/learning.md,
    issue 24)."""
    model = _model(vessel, scenario, mpc_config)
    constraints = MpcConstraints(scenario, model)
    u = ca.SX.sym("u", model.n_u)
    constraints.thruster_limits(u)
    g, _, ubg = constraints.stacked()
    g_fun = ca.Function("g", [u], [g])
    scale = model.forces.force_scale
    rng = np.random.default_rng(24)
    for row, j in enumerate(vessel.azimuth_indices):
        t = vessel.thrusters[j]
        eps, half = model.forces.sector_epsilon[j], math.pi - t.alpha_max
        bound = eps * math.cos(half) / math.cos(half / 2)
        largest = 0.0
        thrust = np.concatenate([np.geomspace(0.05, t.f_max, 40), rng.uniform(0, t.f_max, 40)])
        offset = np.concatenate(
            [np.linspace(-1.5 * half, 1.5 * half, 61), rng.uniform(-math.pi, math.pi, 40)]
        )
        for f, d in zip(np.repeat(thrust, offset.size), np.tile(offset, thrust.size), strict=True):
            force = np.zeros(vessel.n_thrusters)
            alpha = np.array([th.alpha for th in vessel.thrusters])
            force[j], alpha[j] = f, t.forbidden_direction + d
            a = polar_to_cartesian(vessel, force, alpha)
            feasible = float(g_fun(a / scale)[2 * row + 1]) <= ubg[2 * row + 1]
            k = 1 + 2 * row  # a = [tunnel, (fx, fy) per azimuth]
            moved = float(np.hypot(*(project_action(vessel, "cartesian", a) - a)[k : k + 2]))
            if abs(d) >= half:  # admissible: the MPC admits it too
                assert feasible, (t.name, f, d)
            if feasible:
                assert moved <= bound, (t.name, f, d, moved)
                largest = max(largest, moved)
        assert largest > 0.9 * bound  # the bound is attained (near ||f|| = eps cot(h))


def test_nlp__stage_blocks_as_the_layout_says(vessel, scenario, mpc_config):
    for coords in ("cartesian", "polar"):
        nlp = MpcNlp(
            vessel, scenario, dataclasses.replace(mpc_config, action_coordinates=coords, horizon=4)
        )
        lay = nlp.layout
        assert nlp.g.numel() == lay.n_g == len(nlp.lbg) == len(nlp.ubg)
        per_stage = (
            6
            + len(scenario.obstacle_radii)
            + (2 * len(vessel.azimuth_indices) if coords == "cartesian" else 0)
        )
        assert lay.n_stage_g == per_stage
        # equalities: the initial state and each stage's dynamics, nothing else
        equalities = np.flatnonzero(nlp.lbg == nlp.ubg)
        expected = list(range(6)) + [
            6 + i * per_stage + k for i in range(lay.horizon) for k in range(6)
        ]
        assert equalities.tolist() == expected
