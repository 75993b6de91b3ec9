"""Policy sensitivity grad_theta pi_theta(s) from the KKT system at the solution (eq. sensetivity).

dy/dtheta = -(dR/dy)^-1 dR/dtheta on the active-set KKT system, y = (w, lambda_g):
equality constraints and strongly active inequalities (|lambda| > active_tol) keep their KKT
rows; an inactive inequality's row is replaced by d lambda_j = 0 and an active variable bound's
row by dw_i = 0. The rows of u0 give the n_theta x n_a matrix in the MPC's action coordinates
(forces in N). Weakly active constraints (|lambda| <= active_tol while on the bound) make the
derivative one-sided; they are counted and reported as `degenerate`.

The KKT matrix comes from the compiled Hessian and Jacobian (`oracle`), with the rows and
columns of inactive multipliers and bound-held variables replaced by the identity (their
derivatives are 0, so the elimination is exact and the matrix stays symmetric), and is
factorised by a sparse LDL^T (`kkt_ldl`); the 14 right-hand sides reuse the factorisation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from asv_mpc_controller.kkt_ldl import KktLdl
from asv_mpc_controller.mpc import MpcSolution, MpcSolver
from asv_mpc_controller.nlp import N_STATE


@dataclass
class SensitivityResult:
    matrix: np.ndarray  # (n_theta, n_a): d pi / d theta (theta by action)
    valid: bool
    compute_time: float
    n_active: int  # active inequalities + active bounds
    degenerate: int  # weakly active constraints/bounds at the solution
    min_active_multiplier: float
    message: str = ""


class PolicySensitivity:
    """Builds the derivative functions once; `compute(solution)` runs per step."""

    def __init__(
        self, solver: MpcSolver, active_tol: float = 1e-6, bound_tol: float = 1e-6
    ) -> None:
        self.solver = solver
        self.active_tol = active_tol
        self.bound_tol = bound_tol
        nlp = solver.nlp
        lay = nlp.layout
        self._oracle = solver.oracle
        self._kkt = KktLdl(
            lay.n_w, lay.n_g, self._oracle.hessian_sparsity, self._oracle.jacobian_sparsity
        )
        self._u0 = np.arange(lay.control(0).start, lay.control(0).stop)
        self._unit_u0 = np.zeros((lay.n_w + lay.n_g, self._u0.size))
        self._unit_u0[self._u0, np.arange(self._u0.size)] = 1.0
        self._force_scale = np.where(solver.force_mask, solver.forces.force_scale, 1.0)
        self._equality = nlp.lbg == nlp.ubg
        # The stage-0 obstacle constraints involve only the measured state (fixed by s_0 = s_k)
        # and their slacks sigma_0, which appear nowhere else: this block is decoupled from
        # pi, and keeping it makes the KKT matrix singular whenever the vessel rides a
        # tightened obstacle boundary (its row is then a combination of the s_0 rows).
        # dsigma_0 = 0 and dlambda = 0 there leave d pi / d theta unchanged.
        self._decoupled_w = np.zeros(lay.n_w, dtype=bool)
        self._decoupled_w[lay.sigma(0)] = True
        self._decoupled_g = np.zeros(lay.n_g, dtype=bool)
        self._decoupled_g[N_STATE + N_STATE : N_STATE + N_STATE + lay.n_sigma] = True

    def compute(self, sol: MpcSolution) -> SensitivityResult:
        t0 = time.perf_counter()
        nlp = self.solver.nlp
        lay = nlp.layout
        n_theta, n_a = lay.n_theta, lay.n_u
        nan = np.full((n_theta, n_a), np.nan)
        if not sol.success:
            return SensitivityResult(nan, False, 0.0, 0, 0, np.nan, "failed solve: no sensitivity")
        oracle = self._oracle
        g_val = oracle.constraints(sol.w, sol.p)
        h_nz = oracle.hessian_nonzeros(sol.w, sol.p, sol.lam_g)
        j_nz = oracle.jacobian_nonzeros(sol.w, sol.p)
        lam_g, lam_w = sol.lam_g, sol.lam_w
        ineq = ~self._equality
        active_g = self._equality | (np.abs(lam_g) > self.active_tol)
        at_bound = np.abs(lam_w) > self.active_tol
        on_bound_w = (np.abs(sol.w - nlp.lbw) <= self.bound_tol) | (
            np.abs(sol.w - nlp.ubw) <= self.bound_tol
        )
        on_bound_g = (np.abs(g_val - nlp.ubg) <= self.bound_tol) | (
            np.abs(g_val - nlp.lbg) <= self.bound_tol
        )
        degenerate = int(np.sum(on_bound_w & ~at_bound) + np.sum(ineq & on_bound_g & ~active_g))
        # rows that stay KKT rows; the others (and their columns: their dy is 0) -> identity
        keep = np.concatenate([~at_bound & ~self._decoupled_w, active_g & ~self._decoupled_g])
        strong = np.concatenate([np.abs(lam_g[active_g & ineq]), np.abs(lam_w[at_bound])])
        min_mult = float(strong.min()) if strong.size else np.inf
        n_active = int(np.sum(active_g & ineq) + np.sum(at_bound))
        if not self._kkt.factorise(h_nz, j_nz, ~keep):
            return SensitivityResult(
                nan,
                False,
                time.perf_counter() - t0,
                n_active,
                degenerate,
                min_mult,
                "KKT system singular",
            )
        rhs = oracle.theta_rhs(sol.w, sol.p, lam_g) * keep[:, None]
        # only the u0 rows of dy = -K^-1 rhs are needed and K is symmetric: solve for the
        # n_a adjoints K^-1 e_u0 instead of the n_theta columns
        adjoint = self._kkt.solve(self._unit_u0)
        du0 = -(adjoint.T @ rhs) * self._force_scale[:, None]  # (n_a, n_theta)
        valid = bool(np.all(np.isfinite(du0)))
        return SensitivityResult(
            du0.T.copy(),
            valid,
            time.perf_counter() - t0,
            n_active,
            degenerate,
            min_mult,
            "" if valid else "non-finite sensitivity",
        )
