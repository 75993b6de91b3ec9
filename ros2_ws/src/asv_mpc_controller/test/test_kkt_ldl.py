"""The sensitivity's linear algebra and derivatives: sparse LDL^T, compiled-function calls,
the SX-graph oracle without code generation; the solver's warm start after failed steps."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sps

from asv_mpc_controller.compiled_function import CompiledFunction
from asv_mpc_controller.kkt_ldl import KktLdl
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.theta import THETA_0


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
def test_kkt_ldl__solution_matches_dense_linear_algebra(seed: int) -> None:
    h, jac, h_sp, j_sp, h_nz, j_nz = _random_kkt(seed)
    n_w, n_g = h.shape[0], jac.shape[0]
    kkt = KktLdl(n_w, n_g, h_sp, j_sp)
    dense = np.block([[h, jac.T], [jac, np.zeros((n_g, n_g))]])
    assert kkt.factorise(h_nz, j_nz, None)
    rhs = np.random.default_rng(seed + 10).normal(size=n_w + n_g)
    assert np.allclose(kkt.solve(rhs), np.linalg.solve(dense, rhs), atol=1e-9)
    columns = np.random.default_rng(seed + 30).normal(size=(n_w + n_g, 3))
    assert np.allclose(kkt.solve(columns), np.linalg.solve(dense, columns), atol=1e-9)
    # fixed rows/columns become identity rows: the rest is the reduced system
    fixed = np.zeros(n_w + n_g, dtype=bool)
    fixed[[1, 4, n_w + 2]] = True
    assert kkt.factorise(h_nz, j_nz, fixed)
    dense = np.block([[h, jac.T], [jac, np.zeros((n_g, n_g))]])
    dense[fixed, :] = 0.0
    dense[:, fixed] = 0.0
    dense[fixed, fixed] = 1.0
    rhs = np.random.default_rng(seed + 20).normal(size=n_w + n_g)
    assert np.allclose(kkt.solve(rhs), np.linalg.solve(dense, rhs), atol=1e-9)


@pytest.fixture(scope="module")
def solver(vessel, scenario, mpc_config) -> MpcSolver:
    return MpcSolver(vessel, scenario, mpc_config)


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


class _Counting:
    """An IPOPT nlpsol that counts its calls."""

    def __init__(self, solver: ca.Function) -> None:
        self.solver, self.calls = solver, 0

    def __call__(self, **kwargs: object) -> dict:
        self.calls += 1
        return self.solver(**kwargs)

    def stats(self) -> dict:
        return self.solver.stats()


def test_solver__after_a_failed_step__warm_starts_from_the_last_good_plan(
    vessel, scenario, mpc_config, start
) -> None:
    solver = MpcSolver(vessel, scenario, mpc_config)
    ref = scenario.reference_horizon(0.0, mpc_config.horizon)
    first = solver.solve(start, THETA_0, ref)  # cold
    assert first.success
    for _ in range(2):  # two failed steps (as the policy's fault drill makes them)
        solver.failed_solution("injected failure", start, THETA_0, ref)
    assert solver.warm_start() is not None, "two failed steps must not drop the last good plan"
    warm = _Counting(solver._solver_warm)
    solver._solver_warm = warm
    sol = solver.solve(start, THETA_0, ref)  # warm, from the plan shifted by three steps
    assert sol.success, sol.status
    assert warm.calls == 1, "the warm-started IPOPT solved it"
    solver.reset()
    assert solver.warm_start() is None  # an episode's first step: cold again


def test_solve_and_sensitivity__same_without_code_generation(
    vessel, scenario, mpc_config, start
) -> None:
    """The SX-graph oracle (no C compiler) gives the warm solve and the sensitivity the same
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
        sol = solver.solve(moved, THETA_0, ref)  # warm
        assert sol.success, sol.status
        sens = PolicySensitivity(solver).compute(sol)
        assert sens.valid
        results[codegen] = (sol.action, sens.matrix)
    assert np.allclose(results[False][0], results[True][0], atol=1e-6)
    assert np.allclose(results[False][1], results[True][1], rtol=1e-5, atol=1e-6)
