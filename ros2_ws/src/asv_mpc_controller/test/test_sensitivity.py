"""grad_theta pi from the KKT system vs central finite differences of re-solved pi (docs/mpc.md)."""

from __future__ import annotations

import numpy as np
import pytest

from asv_mpc_controller.fd_check import compare, finite_difference_sensitivity
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.sensitivity import PolicySensitivity
from asv_mpc_controller.theta import THETA_0


@pytest.fixture(scope="module")
def tight_solver(vessel, scenario, tight_config):
    return MpcSolver(vessel, scenario, tight_config)


@pytest.mark.parametrize("index", [0, 2, 3])
def test_sensitivity__matches_finite_differences__closed_loop_states(
    tight_solver, scenario, closed_loop_states, index
):
    state = closed_loop_states[index]
    proj = scenario.path.project(state, 0.0, scenario.path.length)
    ref = scenario.reference_horizon(proj, tight_solver.config.horizon)
    tight_solver.reset()
    sol = tight_solver.solve(state, THETA_0, ref)
    assert sol.success, sol.status
    result = PolicySensitivity(tight_solver).compute(sol)
    assert result.valid and result.degenerate == 0, result
    assert result.matrix.shape == (14, 5)
    fd, ok = finite_difference_sensitivity(tight_solver, state, THETA_0, ref, sol)
    assert ok
    cmp = compare(result.matrix, fd, ok)
    assert cmp.relative_error < 1e-4, cmp.relative_error
    # the derivative is not trivially zero: theta moves the policy
    assert np.max(np.abs(fd)) > 1e-3


def test_sensitivity__failed_solve__is_invalid(tight_solver, scenario):
    from asv_mpc_controller.mpc import MpcSolution

    lay = tight_solver.nlp.layout
    bad = MpcSolution(
        False,
        "x",
        0,
        0.0,
        np.full(5, np.nan),
        np.zeros(3),
        np.zeros(3),
        np.full(lay.n_w, np.nan),
        np.zeros(lay.n_g),
        np.zeros(lay.n_w),
        np.zeros(lay.n_p),
        np.nan,
    )
    res = PolicySensitivity(tight_solver).compute(bad)
    assert not res.valid and np.all(np.isnan(res.matrix))
