"""The MPC's fast path: sparse LDL^T with inertia, compiled-function calls, interior point."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sps

from asv_mpc_controller.compiled_function import CompiledFunction
from asv_mpc_controller.interior_point import InteriorPoint, InteriorPointOptions
from asv_mpc_controller.kkt_ldl import KktLdl
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.theta import THETA_0
from asv_sim.simulator import Simulator


def _random_kkt(seed: int, n_w: int = 30, n_g: int = 12):
    rng = np.random.default_rng(seed)
    h = sps.random(n_w, n_w, density=0.2, random_state=rng).toarray()
    h = h + h.T + np.diag(rng.normal(0.0, 1.0, n_w))  # indefinite
    h_upper = sps.triu(sps.csc_matrix(h + np.eye(n_w) * 1e-300)).tocsc()  # keep the diagonal
    jac = sps.random(n_g, n_w, density=0.3, random_state=rng).toarray() + np.eye(n_g, n_w)
    jac_sp = sps.csc_matrix(jac)
    hu = h_upper.tocoo()
    jc = jac_sp.tocoo()
    order_h = np.lexsort((hu.row, hu.col))  # column-major, as CasADi stores nonzeros
    order_j = np.lexsort((jc.row, jc.col))
    h_sp = (hu.row[order_h], hu.col[order_h])
    j_sp = (jc.row[order_j], jc.col[order_j])
    return h, jac, h_sp, j_sp, hu.data[order_h], jc.data[order_j]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kkt_ldl__inertia_and_solution_match_dense_linear_algebra(seed: int) -> None:
    h, jac, h_sp, j_sp, h_nz, j_nz = _random_kkt(seed)
    n_w, n_g = h.shape[0], jac.shape[0]
    kkt = KktLdl(n_w, n_g, h_sp, j_sp)
    for delta in (0.0, 5.0):
        dense = np.block([[h + delta * np.eye(n_w), jac.T], [jac, np.zeros((n_g, n_g))]])
        assert kkt.factorise(h_nz, j_nz, None, delta)
        eig = np.linalg.eigvalsh(dense)
        assert kkt.n_negative == int(np.sum(eig < 0))
        rhs = np.random.default_rng(seed + 10).normal(size=n_w + n_g)
        assert np.allclose(kkt.solve(rhs), np.linalg.solve(dense, rhs), atol=1e-9)
    # fixed rows/columns become identity rows: the rest is the reduced system
    fixed = np.zeros(n_w + n_g, dtype=bool)
    fixed[[1, 4, n_w + 2]] = True
    assert kkt.factorise(h_nz, j_nz, fixed, 0.0)
    dense = np.block([[h, jac.T], [jac, np.zeros((n_g, n_g))]])
    dense[fixed, :] = 0.0
    dense[:, fixed] = 0.0
    dense[fixed, fixed] = 1.0
    rhs = np.random.default_rng(seed + 20).normal(size=n_w + n_g)
    assert np.allclose(kkt.solve(rhs), np.linalg.solve(dense, rhs), atol=1e-9)


@pytest.fixture(scope="module")
def solver(vessel, scenario, mpc_config) -> MpcSolver:
    return MpcSolver(vessel, scenario, mpc_config)


@pytest.fixture(scope="module")
def ipopt_config(mpc_config):
    return dataclasses.replace(
        mpc_config, solver=dataclasses.replace(mpc_config.solver, fast_path=False)
    )


def test_compiled_function__equals_casadi_external(solver: MpcSolver, start) -> None:
    if solver.library is None:
        pytest.skip(f"no compiled MPC library (code generation: {solver.codegen_error})")
    rng = np.random.default_rng(0)
    w = rng.normal(size=solver.nlp.layout.n_w)
    lam = rng.normal(size=solver.nlp.layout.n_g)
    ref = solver.scenario.reference_horizon(0.0, solver.config.horizon)
    p = solver.nlp.parameters(THETA_0, start, ref)
    for name, args in (
        ("nlp_f", (w, p)),
        ("nlp_g", (w, p)),
        ("nlp_grad", (w, p, 1.0, lam)),
        ("nlp_jac_g", (w, p)),
        ("nlp_hess_l", (w, p, 0.7, lam)),
    ):
        fast = CompiledFunction(solver.library, name)(*args)
        ext = ca.external(name, solver.library)(*args)
        ext = ext if isinstance(ext, tuple) else (ext,)
        for a, b in zip(fast, ext, strict=True):
            assert np.array_equal(a, np.asarray(ca.DM(b).nonzeros())), name


def _closed_loop_guesses(vessel, scenario, config, steps: int):
    """(state, reference, shifted IPOPT warm start) along an IPOPT-only closed loop, seed 0."""
    chain = MpcSolver(vessel, scenario, config)
    sim = Simulator(vessel, scenario.config)
    state = sim.reset(seed=0).s
    projection, out = 0.0, []
    for _ in range(steps):
        projection = scenario.path.project(state, projection, scenario.config.projection_window)
        ref = scenario.reference_horizon(projection, config.horizon)
        guess = chain.warm_start()
        sol = chain.solve(state, THETA_0, ref)
        assert sol.success, sol.status
        if guess is not None:
            out.append((state.copy(), ref, guess))
        state = sim.step(sol.force, sol.alpha).state.s
    return out


@pytest.mark.slow
def test_interior_point__kkt_point_and_same_optimum_as_tight_ipopt(
    vessel, scenario, ipopt_config
) -> None:
    """From the same warm starts as IPOPT: the fast path returns KKT points (checked on the SX
    graph, independently of the solver's own derivatives) and, on most steps, IPOPT's optimum
    to tolerance. The MPC is non-convex: where the two solvers' paths part, each may end in
    a different local minimum; benchmarks/mpc_accuracy.py measures how often."""
    guesses = _closed_loop_guesses(vessel, scenario, ipopt_config, 31)
    tight = MpcSolver(
        vessel,
        scenario,
        dataclasses.replace(
            ipopt_config,
            solver=dataclasses.replace(
                ipopt_config.solver, tol=1e-12, acceptable_tol=1e-12, max_iter=500
            ),
        ),
    )
    nlp = tight.nlp
    fast = InteriorPoint(nlp, tight.oracle, InteriorPointOptions(tol=1e-8))
    lam = ca.SX.sym("lam", nlp.layout.n_g)
    grad = ca.Function(
        "grad", [nlp.w, nlp.p, lam], [ca.gradient(nlp.f + ca.dot(lam, nlp.g), nlp.w)]
    )
    g_fn = ca.Function("g", [nlp.w, nlp.p], [nlp.g])
    agree = 0
    for state, ref, (w0, lam_g0, lam_w0) in guesses:
        w0 = w0.copy()
        w0[nlp.layout.state(0)] = state
        p = nlp.parameters(THETA_0, state, ref)
        res = fast.solve(p, w0, lam_g0, lam_w0)
        assert res is not None, fast.failure
        stationarity = np.array(grad(res.w, p, res.lam_g)).ravel() + res.lam_w
        g = np.array(g_fn(res.w, p)).ravel()
        assert np.abs(stationarity).max() < 1e-6
        assert np.all(g <= nlp.ubg + 1e-8) and np.all(g >= nlp.lbg - 1e-8)
        assert np.all(res.w >= nlp.lbw) and np.all(res.w <= nlp.ubw)
        ineq = nlp.lbg < nlp.ubg
        assert np.all(res.lam_g[ineq] >= 0.0)
        assert np.abs(res.lam_g[ineq] * (g - nlp.ubg)[ineq]).max() < 1e-7  # complementarity
        tight.reset()
        ref_sol = tight.solve(state, THETA_0, ref, guess=(w0, lam_g0, lam_w0))
        assert ref_sol.success, ref_sol.status
        u_fast = tight.variables_to_action(res.w[nlp.layout.control(0)])
        agree += int(np.abs(u_fast - ref_sol.action).max() <= 1e-3)  # N
    print(f"fast path == tight IPOPT (|du0| <= 1e-3 N) on {agree} of {len(guesses)} steps")
    assert agree >= 2 * len(guesses) // 3, f"{agree} of {len(guesses)} steps agree"


def test_interior_point__from_the_optimum__stays_there(solver: MpcSolver, start) -> None:
    solver.reset()
    ref = solver.scenario.reference_horizon(0.0, solver.config.horizon)
    first = solver.solve(start, THETA_0, ref)  # cold: IPOPT
    assert first.success and "interior_point" not in first.status
    res = solver.fast_path.solve(first.p, first.w, first.lam_g, first.lam_w)
    assert res is not None, solver.fast_path.failure
    assert res.iterations <= 6
    u0 = solver.variables_to_action(res.w[solver.nlp.layout.control(0)])
    assert np.abs(u0 - first.action).max() < 1e-3  # N
    assert abs(res.cost - first.cost) < 1e-5 * abs(first.cost)


def test_solver__fast_path_failure__falls_back_to_ipopt_and_says_so(
    vessel, scenario, mpc_config, start
) -> None:
    solver = MpcSolver(vessel, scenario, mpc_config)
    solver.fast_path.options = InteriorPointOptions(max_iter=0)  # fails at once
    ref = scenario.reference_horizon(0.0, mpc_config.horizon)
    assert solver.solve(start, THETA_0, ref).success  # cold start: IPOPT
    sol = solver.solve(start, THETA_0, ref)  # warm: fast path fails, IPOPT solves
    assert sol.success
    assert sol.status.startswith("interior_point: no convergence in 0 iterations; IPOPT: ")
    solver.fast_path.options = InteriorPointOptions()
    sol = solver.solve(start, THETA_0, ref)
    assert sol.success and sol.status == "Solve_Succeeded (interior_point)"


def test_solver__fast_path_evaluation_error__falls_back_to_ipopt(
    vessel, scenario, mpc_config, start, monkeypatch
) -> None:
    solver = MpcSolver(vessel, scenario, mpc_config)
    ref = scenario.reference_horizon(0.0, mpc_config.horizon)
    assert solver.solve(start, THETA_0, ref).success

    def broken(*_args: object) -> None:
        raise RuntimeError("nlp_hess_l returned 1")

    monkeypatch.setattr(solver.fast_path, "solve", broken)
    sol = solver.solve(start, THETA_0, ref)
    assert sol.success
    assert sol.status.startswith("interior_point: exception: nlp_hess_l returned 1; IPOPT: ")


def test_solver__after_a_failed_step__warm_starts_from_the_last_good_plan(
    vessel, scenario, mpc_config, start
) -> None:
    solver = MpcSolver(vessel, scenario, mpc_config)
    ref = scenario.reference_horizon(0.0, mpc_config.horizon)
    assert solver.solve(start, THETA_0, ref).success  # cold: IPOPT
    for _ in range(2):  # two failed steps (as the policy's fault drill makes them)
        solver.failed_solution("injected failure", start, THETA_0, ref)
    sol = solver.solve(start, THETA_0, ref)
    assert sol.success and sol.status == "Solve_Succeeded (interior_point)"  # warm, not cold
    solver.reset()
    assert "interior_point" not in solver.solve(start, THETA_0, ref).status  # cold again


def test_fast_path_and_sensitivity__same_without_code_generation(
    vessel, scenario, mpc_config, start
) -> None:
    """The SX-graph oracle (no C compiler) gives the fast path and the sensitivity the same
    numbers as the compiled library."""
    from asv_mpc_controller.sensitivity import PolicySensitivity

    ref = scenario.reference_horizon(0.0, mpc_config.horizon)
    results = {}
    for codegen in (False, True):
        cfg = dataclasses.replace(
            mpc_config, solver=dataclasses.replace(mpc_config.solver, codegen=codegen)
        )
        solver = MpcSolver(vessel, scenario, cfg)
        if codegen and solver.library is None:
            pytest.skip(f"no compiled MPC library (code generation: {solver.codegen_error})")
        assert solver.solve(start, THETA_0, ref).success
        moved = start + np.array([0.02, -0.01, 0.01, 0.0, 0.0, 0.0])
        sol = solver.solve(moved, THETA_0, ref)
        assert sol.status == "Solve_Succeeded (interior_point)", sol.status
        sens = PolicySensitivity(solver).compute(sol)
        assert sens.valid
        results[codegen] = (sol.action, sens.matrix)
    assert np.allclose(results[False][0], results[True][0], atol=1e-6)
    assert np.allclose(results[False][1], results[True][1], rtol=1e-5, atol=1e-6)
