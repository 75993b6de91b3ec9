"""Sparse LDL^T of the MPC's active-set KKT matrix, for the policy sensitivity.

K = [[H, J^T], [J, 0]] on a fixed pattern (the compiled Hessian and Jacobian), where "fixed"
rows and columns (inactive multipliers, variables held at a bound, the decoupled stage-0
block) are replaced by the identity so the pattern never changes. QDLDL factorises it
(measured ~0.1 ms for this 1638 x 1638 matrix, vs ~0.7 ms per MUMPS factorisation inside
IPOPT). A tiny quasi-definite shift keeps the pivots nonzero; one step of iterative
refinement against the unshifted matrix removes its effect on the solution.
"""

from __future__ import annotations

import numpy as np
import qdldl
import scipy.sparse as sps


class KktLdl:
    """Assemble / factorise / solve the KKT matrix of an NLP with n_w variables, n_g rows."""

    def __init__(
        self,
        n_w: int,
        n_g: int,
        hessian_sparsity: tuple[np.ndarray, np.ndarray],  # (rows, cols) of the upper triangle
        jacobian_sparsity: tuple[np.ndarray, np.ndarray],  # (rows, cols) of J (n_g x n_w)
        quasi_definite_shift: float = 1e-10,
    ) -> None:
        h_rows, h_cols = (np.asarray(a) for a in hessian_sparsity)
        j_rows, j_cols = (np.asarray(a) for a in jacobian_sparsity)
        if np.any(h_rows > h_cols):
            raise ValueError("the Hessian sparsity must be upper triangular")
        n = n_w + n_g
        self.n = n
        rows = np.concatenate([h_rows, j_cols, np.arange(n)])
        cols = np.concatenate([h_cols, n_w + j_rows, np.arange(n)])
        pattern = sps.csc_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n))
        pattern.sum_duplicates()
        pattern.sort_indices()
        entry_cols = np.repeat(np.arange(n), np.diff(pattern.indptr))
        linear = entry_cols.astype(np.int64) * n + pattern.indices
        source = cols.astype(np.int64) * n + rows
        self._pos = np.searchsorted(linear, source)  # pattern position of every source entry
        self._n_src = h_rows.size + j_rows.size
        self._src_pos = self._pos[: self._n_src]
        assert np.unique(self._src_pos).size == self._n_src
        self._no_fixed = np.zeros(n, dtype=bool)
        self._indices, self._indptr = pattern.indices, pattern.indptr
        self._rows, self._cols = pattern.indices, entry_cols
        self._diag = self._pos[-n:]
        self._strict_upper = self._rows < self._cols
        self._nnz = pattern.nnz
        self._shift = np.r_[np.full(n_w, quasi_definite_shift), np.full(n_g, -quasi_definite_shift)]
        self._solver: qdldl.Solver | None = None
        self._matrix: sps.csc_matrix | None = None
        self._data = np.zeros(self._nnz)

    def factorise(
        self,
        hessian: np.ndarray,
        jacobian: np.ndarray,
        fixed: np.ndarray | None = None,
    ) -> bool:
        """Factorise K for the given nonzeros (``fixed`` rows and columns: identity); False if
        the factorisation broke down."""
        data = np.zeros(self._nnz)
        data[self._src_pos] = np.concatenate([hessian, jacobian])  # distinct positions
        if fixed is None:
            fixed = self._no_fixed
        else:
            data *= ~(fixed[self._rows] | fixed[self._cols])
        data[self._diag] += fixed
        self._data = data.copy()  # unshifted, for the refinement's products
        data[self._diag] += np.where(fixed, 0.0, self._shift)
        if self._matrix is None:
            shape = (self.n, self.n)
            self._matrix = sps.csc_matrix((data, self._indices, self._indptr), shape=shape)
        else:
            self._matrix.data[:] = data
        shifted = self._matrix
        try:
            if self._solver is None:
                self._solver = qdldl.Solver(shifted, upper=True)
            else:
                self._solver.update(shifted, upper=True)
            d = self._solver.factors()[1]
        except (RuntimeError, ValueError):
            self._solver = None
            return False
        return bool(np.all(np.isfinite(d)) and not np.any(d == 0.0))

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """K x (unshifted) from the stored upper triangle."""
        if x.ndim == 2:
            return np.column_stack([self.matvec(x[:, j]) for j in range(x.shape[1])])
        rows, cols, data = self._rows, self._cols, self._data
        strict = data * self._strict_upper
        return np.bincount(rows, weights=data * x[cols], minlength=self.n) + np.bincount(
            cols, weights=strict * x[rows], minlength=self.n
        )

    def solve(self, rhs: np.ndarray, refine: bool = True) -> np.ndarray:
        """K^-1 rhs (a vector or columns), by default with one step of iterative refinement."""
        assert self._solver is not None
        x = self._solve_shifted(rhs)
        return x + self._solve_shifted(rhs - self.matvec(x)) if refine else x

    def _solve_shifted(self, rhs: np.ndarray) -> np.ndarray:
        if rhs.ndim == 1:
            return self._solver.solve(rhs)
        return np.column_stack([self._solver.solve(rhs[:, j]) for j in range(rhs.shape[1])])
