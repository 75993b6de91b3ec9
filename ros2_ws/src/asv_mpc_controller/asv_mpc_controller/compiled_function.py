"""Call a function of a CasADi-generated shared library directly through its C API (ctypes).

`casadi.external` converts every input and output between NumPy and CasADi matrices, which
costs more than evaluating the compiled code itself for the MPC's derivatives (measured:
0.31 ms for the Lagrangian Hessian through `external`). This wrapper keeps preallocated
argument, result and work buffers and passes pointers, so a call costs the C evaluation plus
a few microseconds. Outputs are the nonzeros in CasADi's column-major order, as copies. The
buffers are shared, so one instance must not be called from two threads at once.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class CompiledFunction:
    def __init__(self, library: str | Path, name: str, prefix: str = "mpc_nlp") -> None:
        """``prefix``: the generated file's name, which prefixes its helper symbols."""
        self.name = name
        lib = ctypes.CDLL(str(library))
        int_size = getattr(lib, f"{prefix}_casadi_int_size")
        int_size.restype = ctypes.c_int
        c_int = {4: ctypes.c_int, 8: ctypes.c_longlong}[int_size()]
        self._int_p = ctypes.POINTER(c_int)
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int
        self._fn = fn
        n_in, n_out = getattr(lib, f"{name}_n_in"), getattr(lib, f"{name}_n_out")
        n_in.restype = n_out.restype = c_int
        self.n_in, self.n_out = int(n_in()), int(n_out())
        sp_in, sp_out = getattr(lib, f"{name}_sparsity_in"), getattr(lib, f"{name}_sparsity_out")
        sp_in.restype = sp_out.restype = self._int_p
        sp_in.argtypes = sp_out.argtypes = [c_int]
        self.sparsity_in = [self._sparsity(sp_in(i)) for i in range(self.n_in)]
        self.sparsity_out = [self._sparsity(sp_out(i)) for i in range(self.n_out)]
        work = getattr(lib, f"{name}_work")
        sizes = [c_int(0) for _ in range(4)]
        work.restype = ctypes.c_int
        if work(*[ctypes.byref(s) for s in sizes]) != 0:
            raise RuntimeError(f"{name}_work failed")
        sz_arg, sz_res, sz_iw, sz_w = (max(int(s.value), 1) for s in sizes)
        self._arg = (_DOUBLE_P * max(sz_arg, self.n_in))()
        self._res = (_DOUBLE_P * max(sz_res, self.n_out))()
        self._iw = (c_int * sz_iw)()
        self._w = (ctypes.c_double * sz_w)()
        self._in = [np.zeros(nnz) for nnz in self.nnz_in]
        self._out = [np.zeros(nnz) for nnz in self.nnz_out]
        for i, buf in enumerate(self._out):
            self._res[i] = buf.ctypes.data_as(_DOUBLE_P)
        for i, buf in enumerate(self._in):
            self._arg[i] = buf.ctypes.data_as(_DOUBLE_P)
        checkout = getattr(lib, f"{name}_checkout", None)
        self._mem = 0
        if checkout is not None:
            checkout.restype = ctypes.c_int
            self._mem = int(checkout())
        self._lib = lib  # keep the library loaded

    @staticmethod
    def _sparsity(ptr: ctypes._Pointer) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(nrow, ncol, colind, row) of CasADi's compressed-column sparsity pattern."""
        nrow, ncol = int(ptr[0]), int(ptr[1])
        if int(ptr[2]) == 1:  # compact form of a dense pattern (colind[0] is 0 otherwise)
            colind = np.arange(ncol + 1) * nrow
            return nrow, ncol, colind, np.tile(np.arange(nrow), ncol)
        colind = np.array([int(ptr[2 + j]) for j in range(ncol + 1)])
        nnz = int(colind[-1])
        row = np.array([int(ptr[3 + ncol + k]) for k in range(nnz)])
        return nrow, ncol, colind, row

    @property
    def nnz_in(self) -> list[int]:
        return [int(sp[2][-1]) for sp in self.sparsity_in]

    @property
    def nnz_out(self) -> list[int]:
        return [int(sp[2][-1]) for sp in self.sparsity_out]

    def __call__(self, *inputs: np.ndarray | float) -> list[np.ndarray]:
        for buf, value in zip(self._in, inputs, strict=True):
            buf[:] = value
        status = self._fn(self._arg, self._res, self._iw, self._w, self._mem)
        if status != 0:
            raise RuntimeError(f"{self.name} returned {status}")
        return [buf.copy() for buf in self._out]
