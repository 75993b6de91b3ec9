"""The MPC solution itself: constraints hold, KKT residual ~0, theta acts as the paper says."""

from __future__ import annotations

import casadi as ca
import numpy as np

from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.theta import THETA, THETA_0


def _solve(solver: MpcSolver, scenario, theta: np.ndarray, state: np.ndarray):
    solver.reset()
    ref = scenario.reference_horizon(scenario.path.project(state, 0.0, 40.0), 60)
    sol = solver.solve(state, theta, ref)
    assert sol.success, sol.status
    return sol


def test_solution__satisfies_all_constraints(start, vessel, scenario, tight_config):
    solver = MpcSolver(vessel, scenario, tight_config)
    sol = _solve(solver, scenario, THETA_0, start.copy())
    nlp = solver.nlp
    g = np.array(ca.Function("g", [nlp.w, nlp.p], [nlp.g])(sol.w, sol.p)).ravel()
    tol = 1e-7
    assert np.all(g >= nlp.lbg - tol) and np.all(g <= nlp.ubg + tol)
    assert np.all(sol.w >= nlp.lbw - tol) and np.all(sol.w <= nlp.ubw + tol)
    # independent check of the dynamics residual and the azimuth disc, from the decision vector
    lay = nlp.layout
    s0 = sol.w[lay.state(0)]
    assert np.allclose(s0, start.copy(), atol=1e-9)
    for i in range(lay.horizon):
        u = sol.w[lay.control(i)] * 100.0
        assert np.hypot(u[1], u[2]) <= 200.0 + 1e-5 and np.hypot(u[3], u[4]) <= 200.0 + 1e-5
        assert -100.0 - 1e-6 <= u[0] <= 100.0 + 1e-6
    # polar command recovered from the Cartesian action lies in the allowed azimuth ranges
    lo, hi = vessel.alpha_min, vessel.alpha_max
    assert np.all(sol.alpha >= lo - 1e-9) and np.all(sol.alpha <= hi + 1e-9)
    assert np.all(sol.force >= vessel.f_min - 1e-6) and np.all(sol.force <= vessel.f_max + 1e-6)


def test_solution__kkt_residual_is_zero(start, vessel, scenario, tight_config):
    solver = MpcSolver(vessel, scenario, tight_config)
    sol = _solve(solver, scenario, THETA_0, start.copy())
    nlp = solver.nlp
    lam = ca.SX.sym("lam", nlp.layout.n_g)
    grad = ca.Function(
        "grad", [nlp.w, nlp.p, lam], [ca.gradient(nlp.f + ca.dot(lam, nlp.g), nlp.w)]
    )
    residual = np.array(grad(sol.w, sol.p, sol.lam_g)).ravel() + sol.lam_w
    assert np.max(np.abs(residual)) < 1e-6


def test_theta_g__larger_keeps_prediction_farther_from_obstacle(vessel, scenario, mpc_config):
    solver = MpcSolver(vessel, scenario, mpc_config)
    # a state on the path, 2 m from A: the first obstacle is ahead, within the horizon
    p = scenario.path.point_at_arclength(2.0)
    state = np.array([p[0], p[1], np.pi / 4, 0.4, 0.0, 0.0])
    clearances = []
    for theta_g in (0.2, 0.5, 0.8):
        theta = THETA_0.copy()
        theta[THETA.slices()["theta_g"]] = theta_g
        sol = _solve(solver, scenario, theta, state)
        pred = solver.predicted_states(sol)
        clearances.append(min(scenario.clearance_ratios(s)[0] for s in pred[1:]))
    assert clearances[0] < clearances[1] < clearances[2], clearances
    # the tightened constraint holds: ||p - o|| / (r + r0) >= sqrt(1 + theta_g) (slacks ~0)
    assert clearances[2] >= np.sqrt(1.8) - 5e-3


def test_theta__change_does_not_rebuild_the_nlp(start, vessel, scenario, mpc_config):
    solver = MpcSolver(vessel, scenario, mpc_config)
    before = solver._solver_warm
    theta = THETA_0.copy()
    theta[THETA.slices()["theta_d"]] = 20.0
    _solve(solver, scenario, theta, start.copy())
    assert solver._solver_warm is before


def test_codegen__same_optimum_as_the_symbolic_nlp(start, vessel, scenario, tight_config):
    import dataclasses

    from asv_mpc_controller.mpc_config import SolverConfig

    solvers = {}
    for codegen in (False, True):
        cfg = dataclasses.replace(
            tight_config,
            solver=SolverConfig(tol=1e-10, acceptable_tol=1e-10, max_iter=300, codegen=codegen),
        )
        solvers[codegen] = MpcSolver(vessel, scenario, cfg)
    assert solvers[False].library is None
    assert solvers[True].library is not None, solvers[True].codegen_error
    a = _solve(solvers[False], scenario, THETA_0, start.copy())
    b = _solve(solvers[True], scenario, THETA_0, start.copy())
    assert np.allclose(a.w, b.w, atol=1e-7) and abs(a.cost - b.cost) < 1e-8 * abs(a.cost)


def test_warm_start__headings_follow_the_measured_heading_across_pi(vessel, scenario, mpc_config):
    """The simulator wraps psi to (-pi, pi]: a plan predicted past +pi is shifted by -2 pi
    when the measured heading has wrapped (else s_0 -> s_1 jumps by 2 pi), and left alone
    otherwise."""
    solver = MpcSolver(vessel, scenario, mpc_config)
    lay = solver.nlp.layout
    w = np.zeros(lay.n_w)
    psi = [lay.state(i).start + 2 for i in range(lay.horizon + 1)]
    w[psi] = np.linspace(3.10, 3.40, lay.horizon + 1)
    state = np.array([1.0, 2.0, 3.12 - 2 * np.pi, 0.1, 0.0, 0.02])
    out = solver.with_measured_state(w, state)
    np.testing.assert_array_equal(out[lay.state(0)], state)
    np.testing.assert_allclose(out[psi[1:]], w[psi[1:]] - 2 * np.pi)
    assert np.all(np.abs(np.diff(out[psi])) < 0.1)
    same = solver.with_measured_state(w, np.array([1.0, 2.0, 3.12, 0.1, 0.0, 0.02]))
    np.testing.assert_array_equal(same[psi[1:]], w[psi[1:]])
    assert w[psi[0]] == 3.10  # the guess itself is not modified
