"""A warm-started primal-dual interior-point solver for the MPC NLP (the fast path).

The algorithm is IPOPT's (Waechter & Biegler 2006) in the parts that matter here: the
primal-dual barrier system with slacks for the inequalities, the monotone barrier update,
fraction-to-the-boundary, the filter line search with second-order corrections, and the
inertia correction of the KKT matrix. What differs is the linear algebra and the call
overhead: the condensed KKT matrix is factorised by QDLDL (`kkt_ldl`, ~0.1 ms against ~0.7 ms
for MUMPS in IPOPT on this problem, which is 60-stage banded and tiny) and the compiled
derivatives are called through their C API (`oracle`). It has no restoration phase and no
cold start: it starts from the shifted previous solution, and whenever it cannot finish
(iteration limit, line search or inertia failure) it returns None and the caller solves the
same problem with IPOPT. Its convergence test is IPOPT's scaled optimality error with the
same tolerance, and a result is accepted only where the unregularised KKT matrix has the
inertia of a strict local minimum. Where both solvers end in the same local minimum they agree
to solver tolerance; the MPC is non-convex, and on a few per cent of the steps the two paths
end in different local minima (measured in benchmarks/mpc_accuracy.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from asv_mpc_controller.kkt_ldl import KktLdl
from asv_mpc_controller.nlp import MpcNlp
from asv_mpc_controller.oracle import NlpOracle


@dataclass(frozen=True)
class InteriorPointOptions:
    tol: float = 1e-8  # IPOPT's tol: scaled optimality error of the solution
    max_iter: int = 40  # then IPOPT takes over (it needs ~15 on typical warm starts)
    # give up early (and let IPOPT solve) after this many consecutive steps shorter than
    # short_step: a stalled filter line search, where IPOPT would enter its restoration phase
    max_short_steps: int = 3
    short_step: float = 1e-2
    mu_init: float = 1e-4  # barrier parameter at the warm start (as IPOPT's mu_init)
    bound_push: float = 1e-6  # warm start pushed this far inside bounds; multipliers >= it
    kappa_eps: float = 10.0  # barrier problem solved to kappa_eps * mu before mu decreases
    kappa_mu: float = 0.2
    theta_mu: float = 1.5
    tau_min: float = 0.99  # fraction to the boundary
    s_max: float = 100.0  # IPOPT's scaling threshold of the dual error
    max_soc: int = 4  # second-order corrections per line search
    kappa_sigma: float = 1e10  # bound multipliers kept within mu/(kappa_sigma d), kappa_sigma mu/d


@dataclass
class InteriorPointResult:
    w: np.ndarray
    lam_g: np.ndarray
    lam_w: np.ndarray
    cost: float
    iterations: int


class InteriorPoint:
    def __init__(
        self, nlp: MpcNlp, oracle: NlpOracle, options: InteriorPointOptions | None = None
    ) -> None:
        self.nlp, self.oracle = nlp, oracle
        self.options = options or InteriorPointOptions()
        lay = nlp.layout
        self.n_w, self.n_g = lay.n_w, lay.n_g
        self._kkt = KktLdl(lay.n_w, lay.n_g, oracle.hessian_sparsity, oracle.jacobian_sparsity)
        self._eq = nlp.lbg == nlp.ubg
        self._ineq = ~self._eq
        if np.any(np.isfinite(nlp.lbg[self._ineq])) or np.any(~np.isfinite(nlp.ubg[self._ineq])):
            raise ValueError("the interior-point solver expects inequalities g <= ub")
        self._lower = np.isfinite(nlp.lbw)
        self._upper = np.isfinite(nlp.ubw)
        self._lb = np.where(self._lower, nlp.lbw, 0.0)
        self._ub = np.where(self._upper, nlp.ubw, 0.0)
        self._ubg = nlp.ubg
        self.failure = ""
        self.last_iterations = 0

    # ------------------------------------------------------------------------------------
    def solve(
        self, p: np.ndarray, w0: np.ndarray, lam_g0: np.ndarray, lam_w0: np.ndarray
    ) -> InteriorPointResult | None:
        o = self.options
        lo, up, ineq = self._lower, self._upper, self._ineq
        lb, ub, ubg = self._lb, self._ub, self._ubg
        push = o.bound_push
        # --- warm start, pushed inside the bounds (IPOPT's warm_start_bound_push) ----------
        w = np.array(w0, dtype=float)
        w = np.where(lo, np.maximum(w, lb + push * np.maximum(1.0, np.abs(lb))), w)
        w = np.where(up, np.minimum(w, ub - push * np.maximum(1.0, np.abs(ub))), w)
        f, g, grad_f = self.oracle.objective_constraints_gradient(w, p)
        s = np.maximum(ubg[ineq] - g[ineq], push * np.maximum(1.0, np.abs(ubg[ineq])))
        y = np.array(lam_g0, dtype=float)
        zs = np.maximum(y[ineq], push)
        y[ineq] = zs
        z_l = np.where(lo, np.maximum(-lam_w0, push), 0.0)
        z_u = np.where(up, np.maximum(lam_w0, push), 0.0)
        mu = o.mu_init
        n_z = int(lo.sum() + up.sum() + ineq.sum())
        filt: list[tuple[float, float]] = []
        theta0 = None
        delta_last = 0.0
        short_steps = 0
        d_l, d_u = self._bound_distances(w)
        c = self._residual(g, s)
        jac_t = self.oracle.jacobian_transpose_product
        for it in range(o.max_iter + 1):
            self.last_iterations = it
            j_nz = self.oracle.jacobian_nonzeros(w, p)
            r_w = grad_f + jac_t(j_nz, y) - z_l + z_u
            r_s = y[ineq] - zs
            compl_l, compl_u, compl_s = d_l * z_l, d_u * z_u, s * zs
            # --- convergence (IPOPT's scaled optimality error) ------------------------------
            z_norm = float(np.abs(z_l).sum() + np.abs(z_u).sum() + np.abs(zs).sum())
            s_d = max(o.s_max, (float(np.abs(y).sum()) + z_norm) / (self.n_g + n_z)) / o.s_max
            s_c = max(o.s_max, z_norm / max(n_z, 1)) / o.s_max
            dual_err = max(np.abs(r_w).max(), np.abs(r_s).max(initial=0.0)) / s_d
            primal_err = float(np.abs(c).max())

            compl = np.concatenate([compl_l[lo], compl_u[up], compl_s])

            def compl_err(m: float, compl: np.ndarray = compl, s_c: float = s_c) -> float:
                return float(np.abs(compl - m).max(initial=0.0)) / s_c

            if max(dual_err, primal_err, compl_err(0.0)) <= o.tol:
                if not self._strict_minimum(w, p, y, d_l, d_u, z_l, z_u, s, zs):
                    self.failure = "converged to a point that is not a strict local minimum"
                    return None
                return InteriorPointResult(w, y, z_u - z_l, f, it)
            if it == o.max_iter:
                break
            # --- barrier update (monotone; several decreases at once allowed) --------------
            while max(dual_err, primal_err, compl_err(mu)) <= o.kappa_eps * mu and mu > o.tol / 10:
                mu = max(o.tol / 10, min(o.kappa_mu * mu, mu**o.theta_mu))
                filt = []
            tau = max(o.tau_min, 1.0 - mu)
            # --- search direction ----------------------------------------------------------
            sigma_w = np.where(lo, z_l / d_l, 0.0) + np.where(up, z_u / d_u, 0.0)
            sigma_s = zs / s
            h_nz = self.oracle.hessian_nonzeros(w, p, y)
            # barrier gradient (primal-dual form) and the condensed right-hand side
            grad_phi_w = grad_f - np.where(lo, mu / d_l, 0.0) + np.where(up, mu / d_u, 0.0)
            rhs_w = -(grad_phi_w + jac_t(j_nz, y))
            step = self._direction(h_nz, j_nz, sigma_w, sigma_s, rhs_w, c, s, y, mu, delta_last)
            if step is None:
                return None
            dw, dy, delta = step
            delta_last = delta if delta > 0.0 else delta_last
            ds = -c[ineq] - self.oracle.jacobian_product(j_nz, dw)[ineq]
            dz_l = np.where(lo, mu / d_l - z_l - z_l / d_l * dw, 0.0)
            dz_u = np.where(up, mu / d_u - z_u + z_u / d_u * dw, 0.0)
            dzs = mu / s - zs - sigma_s * ds
            alpha_max = self._primal_max_step(w, s, dw, ds, tau)
            alpha_z = _max_step(
                np.concatenate([z_l[lo], z_u[up], zs]),
                np.concatenate([dz_l[lo], dz_u[up], dzs]),
                tau,
            )
            # --- filter line search with second-order corrections -------------------------
            theta = float(np.abs(c).sum())
            if theta0 is None:
                theta0 = theta
            theta_max = 1e4 * max(1.0, theta0)
            theta_min = 1e-4 * max(1.0, theta0)
            phi = f - mu * (np.log(d_l[lo]).sum() + np.log(d_u[up]).sum() + np.log(s).sum())
            dphi = float(grad_phi_w @ dw - mu * (ds / s).sum())
            ls = _LineSearch(w, s, p, mu, tau, c, j_nz, sigma_s, rhs_w, y, theta, phi, dphi,
                             theta_min, theta_max, filt)  # fmt: skip
            accepted = None
            alpha = alpha_max
            while alpha > 1e-10:
                trial = self._trial(w, s, dw, ds, alpha, p, mu)
                if trial is not None:
                    ok, f_type = self._acceptable(trial, ls, alpha)
                    if ok:
                        accepted = (trial, alpha, f_type, dw, ds, dy)
                        break
                    if alpha == alpha_max and trial.theta >= theta:  # second-order corrections
                        accepted = self._second_order(ls, trial, alpha)
                        if accepted is not None:
                            break
                alpha *= 0.5
            if accepted is None:
                self.failure = f"line search failed at iteration {it}"
                return None
            trial, alpha, f_type, dw, ds, dy = accepted
            short_steps = short_steps + 1 if alpha < o.short_step else 0
            if short_steps >= o.max_short_steps:
                self.failure = f"stalled line search (alpha {alpha:.1e}) at iteration {it}"
                return None
            if not f_type:
                filt.append(((1 - 1e-5) * theta, phi - 1e-8 * theta))
            w, s, f, grad_f, c = trial.w, trial.s, trial.f, trial.grad_f, trial.c
            y = y + alpha * dy
            z_l = z_l + alpha_z * dz_l
            z_u = z_u + alpha_z * dz_u
            zs = zs + alpha_z * dzs
            # kappa_sigma safeguard of the bound multipliers (IPOPT eq. 16)
            d_l, d_u = self._bound_distances(w)
            ks = o.kappa_sigma
            z_l = np.where(lo, np.clip(z_l, mu / (ks * d_l), ks * mu / d_l), 0.0)
            z_u = np.where(up, np.clip(z_u, mu / (ks * d_u), ks * mu / d_u), 0.0)
            zs = np.clip(zs, mu / (ks * s), ks * mu / s)
        self.failure = f"no convergence in {o.max_iter} iterations"
        return None

    # ------------------------------------------------------------------------------------
    def _strict_minimum(
        self,
        w: np.ndarray,
        p: np.ndarray,
        y: np.ndarray,
        d_l: np.ndarray,
        d_u: np.ndarray,
        z_l: np.ndarray,
        z_u: np.ndarray,
        s: np.ndarray,
        zs: np.ndarray,
    ) -> bool:
        """Inertia of the unregularised KKT matrix at the solution: n_w positive, n_g negative
        eigenvalues, i.e. a positive-definite reduced Hessian (second-order sufficiency)."""
        sigma_w = np.where(self._lower, z_l / d_l, 0.0) + np.where(self._upper, z_u / d_u, 0.0)
        diag_g = np.zeros(self.n_g)
        diag_g[self._ineq] = -s / zs
        h_nz = self.oracle.hessian_nonzeros(w, p, y)
        j_nz = self.oracle.jacobian_nonzeros(w, p)
        diagonal = np.concatenate([sigma_w, diag_g])
        return self._kkt.factorise(h_nz, j_nz, None, 0.0, diagonal) and (
            self._kkt.n_negative == self.n_g
        )

    def _direction(
        self,
        h_nz: np.ndarray,
        j_nz: np.ndarray,
        sigma_w: np.ndarray,
        sigma_s: np.ndarray,
        rhs_w: np.ndarray,
        c: np.ndarray,
        s: np.ndarray,
        y: np.ndarray,
        mu: float,
        delta_last: float,
    ) -> tuple[np.ndarray, np.ndarray, float] | None:
        """Solve the condensed primal-dual system with IPOPT's inertia correction."""
        ineq = self._ineq
        diag_g = np.zeros(self.n_g)
        diag_g[ineq] = -1.0 / sigma_s
        rhs_g = -c.copy()
        rhs_g[ineq] -= (mu / s - y[ineq]) / sigma_s
        delta, delta_c = 0.0, 0.0
        for _ in range(30):
            diagonal = np.concatenate([sigma_w, diag_g - delta_c])
            ok = self._kkt.factorise(h_nz, j_nz, None, delta, diagonal)
            if not ok:  # singular: regularise the constraint block (IPOPT's delta_c)
                if delta_c > 0.0:
                    self.failure = "singular KKT matrix"
                    return None
                delta_c = 1e-8 * mu**0.25
                continue
            if self._kkt.n_negative == self.n_g:
                break
            if delta == 0.0:
                delta = 1e-4 if delta_last == 0.0 else max(1e-20, delta_last / 3.0)
            else:
                delta *= 100.0 if delta_last == 0.0 else 8.0
            if delta > 1e20:
                self.failure = "inertia correction failed"
                return None
        else:
            self.failure = "inertia correction did not settle"
            return None
        y_step = self._kkt.solve(np.concatenate([rhs_w, rhs_g]), refine=False)
        if not np.all(np.isfinite(y_step)):
            self.failure = "non-finite search direction"
            return None
        self._diagonal, self._delta = diagonal, delta
        return y_step[: self.n_w], y_step[self.n_w :], delta

    def _trial(
        self,
        w: np.ndarray,
        s: np.ndarray,
        dw: np.ndarray,
        ds: np.ndarray,
        alpha: float,
        p: np.ndarray,
        mu: float,
    ) -> _Trial | None:
        """The trial point w + alpha dw, s + alpha ds, evaluated (None if outside the bounds or
        not finite); f, g and grad f in one call, so an accepted trial needs no other."""
        w_t = w + alpha * dw
        s_t = s + alpha * ds
        lo, up = self._lower, self._upper
        d_l, d_u = w_t[lo] - self._lb[lo], self._ub[up] - w_t[up]
        if np.any(d_l <= 0) or np.any(d_u <= 0) or np.any(s_t <= 0):
            return None
        f_t, g_t, grad_t = self.oracle.objective_constraints_gradient(w_t, p)
        c = self._residual(g_t, s_t)
        theta_t = float(np.abs(c).sum())
        phi_t = f_t - mu * (np.log(d_l).sum() + np.log(d_u).sum() + np.log(s_t).sum())
        if not (np.isfinite(theta_t) and np.isfinite(phi_t)):
            return None
        return _Trial(w_t, s_t, f_t, grad_t, c, theta_t, phi_t)

    def _residual(self, g: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Constraint residual of the slack form: g - ub (equalities), g + s - ub (inequalities)."""
        c = np.where(self._eq, g - self._ubg, 0.0)
        c[self._ineq] = g[self._ineq] + s - self._ubg[self._ineq]
        return c

    def _bound_distances(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """w - lb and ub - w (1 where there is no bound)."""
        return np.where(self._lower, w - self._lb, 1.0), np.where(self._upper, self._ub - w, 1.0)

    def _primal_max_step(
        self, w: np.ndarray, s: np.ndarray, dw: np.ndarray, ds: np.ndarray, tau: float
    ) -> float:
        """Fraction to the boundary of the bounds on w and of s >= 0."""
        lo, up = self._lower, self._upper
        return _max_step(
            np.concatenate([w[lo] - self._lb[lo], self._ub[up] - w[up], s]),
            np.concatenate([dw[lo], -dw[up], ds]),
            tau,
        )

    @staticmethod
    def _acceptable(trial: _Trial, ls: _LineSearch, alpha: float) -> tuple[bool, bool]:
        """IPOPT's filter acceptance: (accepted, f-type step)."""
        theta_t, phi_t = trial.theta, trial.phi
        if theta_t > ls.theta_max:
            return False, False
        if any(theta_t >= tf and phi_t >= pf for tf, pf in ls.filt):
            return False, False
        switching = ls.dphi < 0.0 and alpha * (-ls.dphi) ** 2.3 > ls.theta**1.1
        if ls.theta <= ls.theta_min and switching:
            return phi_t <= ls.phi + 1e-8 * alpha * ls.dphi, True
        return theta_t <= (1 - 1e-5) * ls.theta or phi_t <= ls.phi - 1e-8 * ls.theta, False

    def _second_order(self, ls: _LineSearch, trial: _Trial, alpha: float) -> tuple | None:
        """IPOPT's second-order correction: re-solve with c_soc = alpha c + c(trial)."""
        ineq = self._ineq
        c_soc = alpha * ls.c
        theta_prev = ls.theta
        for _ in range(self.options.max_soc):
            c_soc = c_soc + trial.c
            rhs_g = -c_soc.copy()
            rhs_g[ineq] -= (ls.mu / ls.s - ls.y[ineq]) / ls.sigma_s
            y_step = self._kkt.solve(np.concatenate([ls.rhs_w, rhs_g]), refine=False)
            dw, dy = y_step[: self.n_w], y_step[self.n_w :]
            ds = -c_soc[ineq] - self.oracle.jacobian_product(ls.j_nz, dw)[ineq]
            alpha_soc = self._primal_max_step(ls.w, ls.s, dw, ds, ls.tau)
            trial = self._trial(ls.w, ls.s, dw, ds, alpha_soc, ls.p, ls.mu)
            if trial is None:
                return None
            ok, f_type = self._acceptable(trial, ls, alpha)
            if ok:
                return trial, alpha_soc, f_type, dw, ds, dy
            if trial.theta > 0.99 * theta_prev:
                return None
            theta_prev = trial.theta
        return None


@dataclass
class _Trial:
    """An evaluated trial point of the line search."""

    w: np.ndarray
    s: np.ndarray
    f: float
    grad_f: np.ndarray
    c: np.ndarray  # constraint residual of the slack form
    theta: float  # ||c||_1
    phi: float  # barrier objective


@dataclass
class _LineSearch:
    """What the filter line search and its second-order corrections need of an iterate."""

    w: np.ndarray
    s: np.ndarray
    p: np.ndarray
    mu: float
    tau: float
    c: np.ndarray
    j_nz: np.ndarray
    sigma_s: np.ndarray
    rhs_w: np.ndarray
    y: np.ndarray
    theta: float
    phi: float
    dphi: float
    theta_min: float
    theta_max: float
    filt: list[tuple[float, float]]


def _max_step(value: np.ndarray, step: np.ndarray, tau: float) -> float:
    """Largest alpha in (0, 1] with value + alpha step >= (1 - tau) value."""
    neg = step < 0.0
    if not np.any(neg):
        return 1.0
    return float(min(1.0, np.min(-tau * value[neg] / step[neg])))
