"""Central finite differences of pi_theta (re-solving the MPC), for checking the sensitivity."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from asv_mpc_controller.mpc import MpcSolution, MpcSolver


@dataclass
class FdComparison:
    analytic: np.ndarray  # (n_theta, n_a)
    finite_difference: np.ndarray
    max_abs_error: float
    relative_error: float  # max |S - FD| / max |FD|
    solves_ok: bool


def finite_difference_sensitivity(
    solver: MpcSolver,
    state: np.ndarray,
    theta: np.ndarray,
    reference: np.ndarray,
    solution: MpcSolution,
    rel_step: float = 1e-5,
) -> tuple[np.ndarray, bool]:
    """d pi / d theta by central differences, each re-solve warm-started from ``solution``.

    Warm starts keep the re-solves on the same local minimum (cold re-solves can jump).
    """
    guess = (solution.w, solution.lam_g, solution.lam_w)
    n_theta = theta.size
    out = np.zeros((n_theta, solution.action.size))
    ok = True
    for j in range(n_theta):
        h = rel_step * max(1.0, abs(theta[j]))
        plus, minus = theta.copy(), theta.copy()
        plus[j] += h
        minus[j] -= h
        sp = solver.solve(state, plus, reference, guess=guess)
        sm = solver.solve(state, minus, reference, guess=guess)
        ok = ok and sp.success and sm.success
        out[j] = (sp.action - sm.action) / (2 * h)
    return out, ok


def compare(analytic: np.ndarray, fd: np.ndarray, ok: bool) -> FdComparison:
    err = np.abs(analytic - fd)
    scale = max(float(np.max(np.abs(fd))), 1e-12)
    return FdComparison(analytic, fd, float(err.max()), float(err.max() / scale), ok)
