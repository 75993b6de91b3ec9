"""Policy sensitivity grad_theta pi_theta(s) from the KKT system at the solution (eq. sensetivity).

dy/dtheta = -(dR/dy)^-1 dR/dtheta on the active-set KKT system, y = (w, lambda_g):
equality constraints and strongly active inequalities (|lambda| > active_tol) keep their KKT
rows; an inactive inequality's row is replaced by d lambda_j = 0 and an active variable bound's
row by dw_i = 0. The rows of u0 give the n_theta x n_a matrix in the MPC's action coordinates
(forces in N). Weakly active constraints (|lambda| <= active_tol while on the bound) make the
derivative one-sided; they are counted and reported as `degenerate`.

The KKT matrix and right-hand side are one CasADi SX function whose output is the vector of
their (fixed-structure) nonzeros, so a call costs one evaluation and one sparse LU.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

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
    """Builds the KKT derivative function once; `compute(solution)` runs per step."""

    def __init__(
        self, solver: MpcSolver, active_tol: float = 1e-6, bound_tol: float = 1e-6
    ) -> None:
        self.solver = solver
        self.active_tol = active_tol
        self.bound_tol = bound_tol
        nlp = solver.nlp
        lay = nlp.layout
        w, p = nlp.w, nlp.p
        lam = ca.SX.sym("lam", lay.n_g)
        grad_l = ca.gradient(nlp.f + ca.dot(lam, nlp.g), w)
        hess = ca.jacobian(grad_l, w)
        jac = ca.jacobian(nlp.g, w)
        kkt = ca.blockcat([[hess, jac.T], [jac, ca.SX(lay.n_g, lay.n_g)]])
        rhs = ca.vertcat(ca.jacobian(grad_l, p), ca.jacobian(nlp.g, p))[:, lay.p_theta]
        self._kkt_sp = kkt.sparsity()
        self._rhs_sp = rhs.sparsity()
        self._kkt_fun = ca.Function(
            "kkt_values", [w, p, lam], [ca.vertcat(kkt.nz[:], rhs.nz[:]), nlp.g]
        )
        self._n_kkt_nz = kkt.nnz()
        self._n = lay.n_w + lay.n_g
        self._rhs_rows = np.array(self._rhs_sp.row())
        self._rhs_colind = np.array(self._rhs_sp.colind())
        self._prepare_staged_structure(lay)
        self._u0 = np.arange(lay.control(0).start, lay.control(0).stop)
        self._force_scale = np.where(solver.force_mask, solver.config.force_scale, 1.0)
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

    def _prepare_staged_structure(self, lay: object) -> None:
        """Order y stage by stage (w_i, then the multipliers of constraint block i): the KKT
        matrix becomes block-banded and a natural-order sparse LU is cheap (measured: 2.3 ms vs
        4.7 ms with COLAMD on the unordered matrix)."""
        n_w, gw = lay.n_w, lay.n_stage_g
        perm: list[int] = []
        for i in range(lay.horizon + 1):
            perm += range(i * lay.stage_w, min((i + 1) * lay.stage_w, n_w))
            if i == 0:
                perm += range(n_w, n_w + 6)
            if i < lay.horizon:
                perm += range(n_w + 6 + i * gw, n_w + 6 + (i + 1) * gw)
            else:
                perm += range(n_w + 6 + lay.horizon * gw, self._n)
        self._perm = np.array(perm)
        assert np.array_equal(np.sort(self._perm), np.arange(self._n))
        rows = np.array(self._kkt_sp.row())
        colind = np.array(self._kkt_sp.colind())
        index = sps.csc_matrix(
            (np.arange(1, self._n_kkt_nz + 1, dtype=float), rows, colind), shape=(self._n, self._n)
        )
        # union with the diagonal (entries there may be replaced by the identity) ...
        union = (index + sps.eye(self._n, format="csc") * 0.5).tocsc()
        union = union[self._perm][:, self._perm].tocsc()
        union.sort_indices()
        # ... then data positions: source nonzero index (0 = none) and diagonal positions
        self._src = np.floor(union.data).astype(int)
        self._p_rows = union.indices.copy()
        self._p_colind = union.indptr.copy()
        cols = np.repeat(np.arange(self._n), np.diff(self._p_colind))
        self._diag_pos = np.flatnonzero(self._p_rows == cols)
        assert self._diag_pos.size == self._n

    def compute(self, sol: MpcSolution) -> SensitivityResult:
        t0 = time.perf_counter()
        nlp = self.solver.nlp
        lay = nlp.layout
        n_theta, n_a = lay.n_theta, lay.n_u
        nan = np.full((n_theta, n_a), np.nan)
        if not sol.success:
            return SensitivityResult(nan, False, 0.0, 0, 0, np.nan, "failed solve: no sensitivity")
        values, g_dm = self._kkt_fun(sol.w, sol.p, sol.lam_g)
        values = np.asarray(values).ravel()
        g_val = np.asarray(g_dm).ravel()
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
        keep = np.concatenate(
            [~at_bound & ~self._decoupled_w, active_g & ~self._decoupled_g]
        )  # rows that stay KKT rows
        kkt_values = np.concatenate([[0.0], values[: self._n_kkt_nz]])
        keep_p = keep[self._perm]
        data = kkt_values[self._src] * keep_p[self._p_rows]
        data[self._diag_pos] += ~keep_p
        kkt = sps.csc_matrix((data, self._p_rows, self._p_colind), shape=(self._n, self._n))
        rhs_data = values[self._n_kkt_nz :] * keep[self._rhs_rows]
        rhs = sps.csc_matrix(
            (rhs_data, self._rhs_rows, self._rhs_colind), shape=(self._n, n_theta)
        ).toarray()[self._perm]
        strong = np.concatenate([np.abs(lam_g[active_g & ineq]), np.abs(lam_w[at_bound])])
        min_mult = float(strong.min()) if strong.size else np.inf
        n_active = int(np.sum(active_g & ineq) + np.sum(at_bound))
        try:
            dy_p = -spla.splu(kkt, permc_spec="NATURAL").solve(rhs)
        except RuntimeError as exc:  # singular KKT matrix
            return SensitivityResult(
                nan,
                False,
                time.perf_counter() - t0,
                n_active,
                degenerate,
                min_mult,
                f"KKT system singular: {exc}",
            )
        dy = np.empty_like(dy_p)
        dy[self._perm] = dy_p
        du0 = dy[self._u0] * self._force_scale[:, None]  # (n_a, n_theta)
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
