"""Numerical derivatives of the MPC NLP for the SQP and the sensitivity, compiled when possible.

With code generation the functions are the ones IPOPT loads from the compiled library
(`nlp_grad`, `nlp_jac_g`, `nlp_hess_l`); without, the same signatures are built on the SX
graph. Only the theta-Jacobian of the KKT residual (the sensitivity's right-hand side) is
always an SX function: it is small (14 columns).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sps

from asv_mpc_controller.nlp import MpcNlp


class NlpOracle:
    def __init__(self, nlp: MpcNlp, library: str | None) -> None:
        lay = nlp.layout
        w, p = nlp.w, nlp.p
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", lay.n_g)
        lagrangian = lam_f * nlp.f + ca.dot(lam_g, nlp.g)
        if library is not None:
            self._f = ca.external("nlp_f", library)
            self._g = ca.external("nlp_g", library)
            self._grad = ca.external("nlp_grad", library)
            self._jac = ca.external("nlp_jac_g", library)
            self._hess = ca.external("nlp_hess_l", library)
        else:
            self._f = ca.Function("nlp_f", [w, p], [nlp.f])
            self._g = ca.Function("nlp_g", [w, p], [nlp.g])
            grad_l = ca.gradient(lagrangian, w)
            self._grad = ca.Function(
                "nlp_grad", [w, p, lam_f, lam_g], [nlp.f, nlp.g, grad_l, ca.SX(lay.n_p, 1)]
            )
            self._jac = ca.Function("nlp_jac_g", [w, p], [nlp.g, ca.jacobian(nlp.g, w)])
            self._hess = ca.Function(
                "nlp_hess_l", [w, p, lam_f, lam_g], [ca.triu(ca.jacobian(grad_l, w))]
            )
        grad_l1 = ca.gradient(nlp.f + ca.dot(lam_g, nlp.g), w)
        rhs = ca.vertcat(ca.jacobian(grad_l1, p), ca.jacobian(nlp.g, p))[:, lay.p_theta]
        self._theta_rhs = ca.Function("theta_rhs", [w, p, lam_g], [rhs])
        rs = self._theta_rhs.sparsity_out(0)
        self._rhs_sp = (np.array(rs.row()), np.array(rs.get_col()), rs.shape)
        hs, js = self._hess.sparsity_out(0), self._jac.sparsity_out(1)
        self.hessian_sparsity = (np.array(hs.row()), np.array(hs.get_col()))
        self.jacobian_sparsity = (np.array(js.row()), np.array(js.get_col()))
        self._h_ccs = (np.array(hs.row()), np.array(hs.colind()))  # CasADi stores CCS
        self._j_ccs = (np.array(js.row()), np.array(js.colind()))
        self._h_diag = self.hessian_sparsity[0] == self.hessian_sparsity[1]
        self._h_diag_pos = np.flatnonzero(self._h_diag)  # nonzero positions of the H_ii
        self._h_diag_index = self.hessian_sparsity[0][self._h_diag_pos]
        self.n_w, self.n_g = lay.n_w, lay.n_g
        self._zero_g = np.zeros(lay.n_g)

    def objective_constraints_gradient(
        self, w: np.ndarray, p: np.ndarray
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """(f, g, grad f) at w."""
        f, g, grad_f, _ = self._grad(w, p, 1.0, self._zero_g)
        return float(f), np.asarray(g).ravel(), np.asarray(grad_f).ravel()

    def objective_constraints(self, w: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray]:
        """(f, g) at w (cheaper: no derivatives), for line searches."""
        return float(self._f(w, p)[0]), np.asarray(self._g(w, p)).ravel()

    def hessian_nonzeros(self, w: np.ndarray, p: np.ndarray, lam_g: np.ndarray) -> np.ndarray:
        """Upper-triangle nonzeros of the Lagrangian Hessian (f + lam_g' g)."""
        return np.asarray(self._hess(w, p, 1.0, lam_g).nonzeros())

    def jacobian_nonzeros(self, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Nonzeros of J in the order of `jacobian_sparsity`."""
        return np.asarray(self._jac(w, p)[1].nonzeros())

    def jacobian(self, w: np.ndarray, p: np.ndarray) -> tuple[sps.csc_matrix, np.ndarray]:
        """J as a sparse matrix and its nonzeros in the order of `jacobian_sparsity`."""
        nz = np.asarray(self._jac(w, p)[1].nonzeros())
        rows, colind = self._j_ccs
        return sps.csc_matrix((nz, rows, colind), shape=(self.n_g, self.n_w)), nz

    def hessian_product(self, h_nz: np.ndarray, x: np.ndarray) -> np.ndarray:
        """H x from the upper-triangle nonzeros of the symmetric Hessian."""
        rows, colind = self._h_ccs
        upper = sps.csc_matrix((h_nz, rows, colind), shape=(self.n_w, self.n_w))
        out = upper @ x + upper.T @ x
        out[self._h_diag_index] -= h_nz[self._h_diag_pos] * x[self._h_diag_index]
        return out

    def theta_rhs(self, w: np.ndarray, p: np.ndarray, lam_g: np.ndarray) -> np.ndarray:
        """d/dtheta of the KKT residual [grad_w L; g]: (n_w + n_g) x n_theta."""
        rows, cols, shape = self._rhs_sp
        out = np.zeros(shape)
        out[rows, cols] = np.asarray(self._theta_rhs(w, p, lam_g).nonzeros())
        return out
