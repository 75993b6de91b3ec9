"""Numerical derivatives of the MPC NLP for the policy sensitivity.

With code generation the functions are the ones IPOPT loads from the compiled library
(`nlp_g`, `nlp_jac_g`, `nlp_hess_l`), called through their C API
(`compiled_function`, 4-15x cheaper per call than `casadi.external`); without a compiled
library the same signatures are built on the SX graph. Every function returns the nonzeros
of its outputs in CasADi's column-major order. Only the theta-Jacobian of the KKT residual
(the sensitivity's right-hand side, 14 columns) is always an SX function.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from asv_mpc_controller.compiled_function import CompiledFunction
from asv_mpc_controller.nlp import MpcNlp


class _SxFunction:
    """A CasADi Function with the call convention of `CompiledFunction` (list of nonzeros)."""

    def __init__(self, fn: ca.Function) -> None:
        self._fn = fn
        self.sparsity_out = [
            (sp.size1(), sp.size2(), np.array(sp.colind()), np.array(sp.row()))
            for sp in (fn.sparsity_out(i) for i in range(fn.n_out()))
        ]

    def __call__(self, *inputs: np.ndarray | float) -> list[np.ndarray]:
        out = self._fn(*inputs)
        out = out if isinstance(out, tuple) else (out,)
        return [np.asarray(ca.DM(o).nonzeros()) for o in out]


class NlpOracle:
    def __init__(self, nlp: MpcNlp, library: str | None) -> None:
        lay = nlp.layout
        w, p = nlp.w, nlp.p
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", lay.n_g)
        names = ("nlp_g", "nlp_jac_g", "nlp_hess_l")
        fns: dict[str, Callable[..., list[np.ndarray]]]
        if library is not None:
            fns = {name: CompiledFunction(library, name) for name in names}
        else:
            grad_l = ca.gradient(lam_f * nlp.f + ca.dot(lam_g, nlp.g), w)
            sx = {
                "nlp_g": ca.Function("nlp_g", [w, p], [nlp.g]),
                "nlp_jac_g": ca.Function("nlp_jac_g", [w, p], [nlp.g, ca.jacobian(nlp.g, w)]),
                "nlp_hess_l": ca.Function(
                    "nlp_hess_l", [w, p, lam_f, lam_g], [ca.triu(ca.jacobian(grad_l, w))]
                ),
            }
            fns = {name: _SxFunction(fn) for name, fn in sx.items()}
        self._g = fns["nlp_g"]
        self._jac, self._hess = fns["nlp_jac_g"], fns["nlp_hess_l"]
        grad_l1 = ca.gradient(nlp.f + ca.dot(lam_g, nlp.g), w)
        rhs = ca.vertcat(ca.jacobian(grad_l1, p), ca.jacobian(nlp.g, p))[:, lay.p_theta]
        self._theta_rhs = ca.Function("theta_rhs", [w, p, lam_g], [rhs])
        rs = self._theta_rhs.sparsity_out(0)
        self._rhs_sp = (np.array(rs.row()), np.array(rs.get_col()), rs.shape)
        _, _, h_colind, h_row = self._hess.sparsity_out[0]
        _, _, j_colind, j_row = self._jac.sparsity_out[1]
        h_col = np.repeat(np.arange(lay.n_w), np.diff(h_colind))
        j_col = np.repeat(np.arange(lay.n_w), np.diff(j_colind))
        if np.any(h_row > h_col):
            raise ValueError("nlp_hess_l must return the upper triangle")
        self.hessian_sparsity = (h_row, h_col)
        self.jacobian_sparsity = (j_row, j_col)

    def constraints(self, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._g(w, p)[0]

    def hessian_nonzeros(
        self, w: np.ndarray, p: np.ndarray, lam_g: np.ndarray, lam_f: float = 1.0
    ) -> np.ndarray:
        """Upper-triangle nonzeros of the Lagrangian Hessian (lam_f f + lam_g' g)."""
        return self._hess(w, p, lam_f, lam_g)[0]

    def jacobian_nonzeros(self, w: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Nonzeros of J in the order of `jacobian_sparsity`."""
        return self._jac(w, p)[1]

    def theta_rhs(self, w: np.ndarray, p: np.ndarray, lam_g: np.ndarray) -> np.ndarray:
        """d/dtheta of the KKT residual [grad_w L; g]: (n_w + n_g) x n_theta."""
        rows, cols, shape = self._rhs_sp
        out = np.zeros(shape)
        out[rows, cols] = np.asarray(self._theta_rhs(w, p, lam_g).nonzeros())
        return out
