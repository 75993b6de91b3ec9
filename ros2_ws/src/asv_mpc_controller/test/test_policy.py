"""Failure ladder, exploration, theta validation and action coordinates of the MPC policy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_model.dynamics import cartesian_to_polar, polar_to_cartesian
from asv_mpc_controller.exploration import ExplorationConfig, project_action
from asv_mpc_controller.policy import CommandSource, MpcPolicy, SolveStatus
from asv_mpc_controller.theta import THETA, THETA_0, validate_theta


def test_failure_ladder__shifted_plan_then_zero_thrust(start, vessel, scenario, mpc_config):
    pol = MpcPolicy(vessel, scenario, mpc_config, compute_sensitivity=False)
    s = start.copy()
    ok = pol.act(s)
    assert ok.status == SolveStatus.SUCCESS and ok.source == CommandSource.MPC
    plan_u1 = pol.solver.variables_to_action(ok.solution.w[pol.solver.nlp.layout.control(1)])
    horizon = mpc_config.horizon
    pol.inject_failures(horizon + 2)
    first = pol.act(s)
    assert first.status == SolveStatus.NOT_CONVERGED and first.solver_message == "injected failure"
    assert first.source == CommandSource.SHIFTED_PLAN
    assert np.allclose(first.policy_action, plan_u1)
    assert not first.sensitivity_valid
    sources = [pol.act(s).source for _ in range(horizon)]
    assert sources[: horizon - 2] == [CommandSource.SHIFTED_PLAN] * (horizon - 2)
    assert sources[-1] == CommandSource.ZERO_THRUST
    last = pol.act(s)
    assert last.source == CommandSource.ZERO_THRUST and np.all(last.force == 0.0)
    assert np.all(np.isfinite(last.alpha))
    # recovery after the injected failures
    back = pol.act(s)
    assert back.status == SolveStatus.SUCCESS and back.source == CommandSource.MPC


def test_policy__refuses_non_finite_state(start, policy, scenario):
    s = start.copy()
    s[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        policy.act(s)


def test_theta__validation_reasons() -> None:
    assert np.array_equal(validate_theta(THETA_0), THETA_0)
    with pytest.raises(ValueError, match="14 entries"):
        validate_theta(THETA_0[:5])
    bad = THETA_0.copy()
    bad[3] = np.inf
    with pytest.raises(ValueError, match="finite"):
        validate_theta(bad)
    bad = THETA_0.copy()
    bad[THETA.slices()["theta_d"]] = -1.0
    with pytest.raises(ValueError, match="theta_d"):
        validate_theta(bad)


def test_theta__update_applies_at_next_solve_with_new_version(start, vessel, scenario, mpc_config):
    pol = MpcPolicy(vessel, scenario, mpc_config, compute_sensitivity=False)
    s = start.copy()
    v0 = pol.act(s).theta_version
    new = THETA_0.copy()
    new[0] = 1.0
    pol.set_theta(new)
    assert pol.theta[0] == THETA_0[0]  # not yet
    out = pol.act(s)
    assert out.theta_version == v0 + 1 and out.theta[0] == 1.0
    with pytest.raises(ValueError):
        pol.set_theta(np.full(14, np.nan))
    assert pol.act(s).theta[0] == 1.0


def test_exploration__off_by_default_and_seeded_when_on(start, vessel, scenario, mpc_config):
    pol = MpcPolicy(vessel, scenario, mpc_config, compute_sensitivity=False)
    out = pol.act(start.copy())
    assert np.array_equal(out.applied_action, out.policy_action)
    runs = []
    for _ in range(2):
        p = MpcPolicy(
            vessel,
            scenario,
            mpc_config,
            compute_sensitivity=False,
            exploration=ExplorationConfig(enabled=True, seed=7),
        )
        runs.append(p.act(start.copy()).applied_action)
    assert np.array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], out.policy_action)


def test_projection__never_leaves_the_admissible_set(vessel) -> None:
    rng = np.random.default_rng(3)
    for _ in range(2000):
        a = rng.normal(0.0, 300.0, 5)
        p = project_action(vessel, "cartesian", a)
        f, alpha = cartesian_to_polar(vessel, p)
        assert vessel.f_min[0] <= p[0] <= vessel.f_max[0]
        assert np.all(f <= vessel.f_max + 1e-9)
        assert np.all(alpha >= vessel.alpha_min - 1e-9) and np.all(alpha <= vessel.alpha_max + 1e-9)
        assert np.allclose(polar_to_cartesian(vessel, f, alpha), p, atol=1e-9)
    # a vector inside thruster 2's forbidden sector (around alpha = pi/2) is rotated to its edge
    inside = project_action(vessel, "cartesian", np.array([0.0, 0.0, 100.0, 0.0, 0.0]))
    f, alpha = cartesian_to_polar(vessel, inside)
    assert math.isclose(f[1], 100.0) and math.isclose(
        abs(alpha[1] + math.pi / 2), 17 * math.pi / 18
    )


def test_status__an_ipopt_exception_on_a_warm_step_is_an_exception(
    start, vessel, scenario, mpc_config, monkeypatch
):
    """IPOPT raises on a warm step: SolveStatus.EXCEPTION (not NaN or not converged), with the
    reason in the message, and the command comes from the failure ladder."""
    pol = MpcPolicy(vessel, scenario, mpc_config, compute_sensitivity=False)
    assert pol.act(start.copy()).status == SolveStatus.SUCCESS  # cold

    def ipopt_raises(**_kwargs: object) -> None:
        raise RuntimeError("nlp_grad_f failed")

    monkeypatch.setattr(pol.solver, "_solver_warm", ipopt_raises)
    out = pol.act(start.copy())
    assert out.status == SolveStatus.EXCEPTION and out.source == CommandSource.SHIFTED_PLAN
    assert out.solver_message.startswith("exception: ")
    assert "nlp_grad_f failed" in out.solver_message


def test_policy__built_in_two_threads_at_once__both_work(vessel, scenario, mpc_config):
    """CasADi graphs are not thread-safe: the in-process mission configures its controllers
    in parallel (MultiThreadedExecutor), which crashed in ``jacobian`` before the build lock."""
    import threading

    built: list[MpcPolicy] = []
    errors: list[BaseException] = []

    def build() -> None:
        try:
            built.append(MpcPolicy(vessel, scenario, mpc_config))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors and len(built) == 2
    state = np.array([0.0, 0.0, np.pi / 4, 0.4, 0.0, 0.0])
    outs = [p.act(state) for p in built]
    assert all(o.status == SolveStatus.SUCCESS for o in outs)
    np.testing.assert_allclose(outs[0].force, outs[1].force, atol=1e-9)
