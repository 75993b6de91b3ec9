"""Compatible DPG gradient, the projected/limited update and the full learning update."""

from __future__ import annotations

import json

import numpy as np
import pytest

from asv_learner.config import THETA_NAMES, LearnerConfig
from asv_learner.dpg import (
    DpgError,
    compatible_dpg_gradient,
    dpg_step,
    dpg_update,
    limit_step,
    project_onto_box,
)
from asv_learner.transitions import Episode, Transition

THETA0 = np.array([0.55, 0.55, 3, 3, 3, 3, 3, 3, 1e-7, 1e-7, 1e-7, 60, 35, 0.5], dtype=float)


def random_bounds(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    lo = rng.normal(size=n) - rng.exponential(size=n)
    hi = lo + rng.exponential(size=n)
    lo[rng.random(n) < 0.2] = -np.inf
    hi[rng.random(n) < 0.2] = np.inf
    return lo, hi


def test_project_onto_box__never_leaves_bounds_and_is_the_nearest_point() -> None:
    rng = np.random.default_rng(0)
    for _ in range(500):
        n = int(rng.integers(1, 20))
        lo, hi = random_bounds(rng, n)
        theta = rng.normal(scale=5.0, size=n)
        proj = project_onto_box(theta, lo, hi)
        assert np.all(proj >= lo) and np.all(proj <= hi)
        inside = (theta >= lo) & (theta <= hi)
        np.testing.assert_array_equal(proj[inside], theta[inside])
        # nearest point: no random feasible point is closer
        feasible = np.clip(proj + rng.normal(size=(20, n)), lo, hi)
        assert np.all(
            np.linalg.norm(feasible - theta, axis=1) >= np.linalg.norm(proj - theta) - 1e-12
        )
    with pytest.raises(DpgError):
        project_onto_box([0.0], [1.0], [0.0])


def test_dpg_step__random_steps__bounds_trust_region_and_relative_cap_hold() -> None:
    rng = np.random.default_rng(1)
    for _ in range(500):
        n = int(rng.integers(1, 16))
        lo, hi = random_bounds(rng, n)
        theta = np.clip(rng.normal(size=n), lo, hi)
        gradient = rng.normal(scale=10.0 ** rng.uniform(-3, 3), size=n)
        radius = float(rng.exponential()) if rng.random() < 0.7 else None
        rho = float(rng.uniform(0.0, 0.5)) if rng.random() < 0.5 else None
        floor = float(rng.uniform(0.1, 2.0))
        res = dpg_step(
            theta,
            gradient,
            learning_rate=float(10.0 ** rng.uniform(-3, 0)),
            lower=lo,
            upper=hi,
            trust_region=radius,
            max_relative_change=rho,
            relative_change_floor=floor,
        )
        after = res.theta_after
        assert np.all(after >= lo) and np.all(after <= hi)
        np.testing.assert_allclose(res.step, after - theta)
        if radius is not None:
            assert np.linalg.norm(res.step) <= radius * (1 + 1e-12)
        if rho is not None:
            assert np.all(np.abs(res.step) <= rho * np.maximum(np.abs(theta), floor) + 1e-12)
        # a descent direction (or no move)
        assert float(res.step @ gradient) <= 1e-12


def test_dpg_step__unconstrained__is_minus_alpha_gradient() -> None:
    res = dpg_step(
        [1.0, 2.0], [0.5, -1.0], learning_rate=0.1, lower=[-np.inf] * 2, upper=[np.inf] * 2
    )
    np.testing.assert_allclose(res.theta_after, [0.95, 2.1])
    assert not res.trust_region_active and res.projected == () and res.relative_limited == ()


def test_limit_step__trust_region_scales_keeping_direction() -> None:
    d, active, clipped = limit_step([3.0, 4.0], [0.0, 0.0], trust_region=1.0)
    np.testing.assert_allclose(d, [0.6, 0.8])
    assert active and clipped == ()
    d, active, _ = limit_step([0.3, 0.4], [0.0, 0.0], trust_region=1.0)
    np.testing.assert_allclose(d, [0.3, 0.4])
    assert not active


def test_limit_step__relative_cap_uses_floor_for_small_parameters() -> None:
    d, _, clipped = limit_step(
        [10.0, -10.0, 0.01], [35.0, 1e-7, 1.0], max_relative_change=0.2, relative_change_floor=1.0
    )
    np.testing.assert_allclose(d, [7.0, -0.2, 0.01])
    assert clipped == (0, 1)


def test_dpg_step__projection_reported_and_theta_d_stays_positive() -> None:
    cfg = LearnerConfig()
    d = THETA_NAMES.index("theta_d")
    gradient = np.zeros(14)
    gradient[d] = 1e6  # a huge push towards theta_d -> -inf
    res = dpg_step(
        THETA0, gradient, learning_rate=1.0, lower=cfg.theta_lower, upper=cfg.theta_upper
    )
    assert res.theta_after[d] == cfg.theta_lower[d] > 0.0
    assert res.projected == (d,)


def test_dpg_step__refuses_bad_input() -> None:
    lo, hi = [0.0, 0.0], [1.0, 1.0]
    with pytest.raises(DpgError, match="gradient"):
        dpg_step([0.5, 0.5], [np.nan, 0.0], learning_rate=0.1, lower=lo, upper=hi)
    with pytest.raises(DpgError, match="outside"):
        dpg_step([1.5, 0.5], [0.0, 0.0], learning_rate=0.1, lower=lo, upper=hi)
    with pytest.raises(DpgError, match="learning_rate"):
        dpg_step([0.5, 0.5], [0.0, 0.0], learning_rate=0.0, lower=lo, upper=hi)
    with pytest.raises(DpgError, match="entries"):
        dpg_step([0.5, 0.5], [0.0], learning_rate=0.1, lower=lo, upper=hi)


def sens_episode(e: int, sens: list[np.ndarray], version: int | None = None) -> Episode:
    ts = tuple(
        Transition(
            episode=e,
            step=k,
            state=np.zeros(6),
            policy_action=np.zeros(s.shape[1]),
            action=np.zeros(s.shape[1]),
            stage_cost=1.0,
            next_state=np.zeros(6),
            policy_sensitivity=s,
            terminal=k == len(sens) - 1,
            theta_version=version,
        )
        for k, s in enumerate(sens)
    )
    return Episode(episode=e, transitions=ts, stage_costs=[1.0] * len(sens), terminated=True)


def test_compatible_dpg_gradient__episode_mean_of_sums_of_s_st_w() -> None:
    rng = np.random.default_rng(2)
    eps = [
        sens_episode(e, [rng.normal(size=(4, 2)) for _ in range(n)])
        for e, n in enumerate((3, 5, 1))
    ]
    w = rng.normal(size=4)
    expected = np.zeros(4)
    for ep in eps:
        for t in ep.transitions:
            s = t.policy_sensitivity
            expected += s @ (s.T @ w)
    expected /= 3
    np.testing.assert_allclose(compatible_dpg_gradient(eps, w), expected, rtol=1e-12)
    # an episode without usable transitions does not count in E_m
    empty = Episode(episode=9, transitions=(), stage_costs=[1.0], terminated=True)
    np.testing.assert_allclose(compatible_dpg_gradient([*eps, empty], w), expected, rtol=1e-12)


def vessel_batch(rng: np.random.Generator, m: int, version: int = 1) -> list[Episode]:
    """Synthetic vessel-shaped episodes (6 states, 5 inputs, 14 parameters) with exploration."""
    eps = []
    for e in range(m):
        n = 30
        s = np.cumsum(rng.normal(scale=0.3, size=(n + 1, 6)), axis=0) + [0, 0, 0.8, 0.4, 0, 0]
        ts = []
        for k in range(n):
            pi = rng.normal(size=5)
            ts.append(
                Transition(
                    episode=e,
                    step=k,
                    state=s[k],
                    policy_action=pi,
                    action=pi + 0.1 * rng.normal(size=5),
                    stage_cost=float(rng.exponential()),
                    next_state=s[k + 1],
                    policy_sensitivity=rng.normal(size=(14, 5)),
                    terminal=k == n - 1,
                    theta_version=version,
                )
            )
        eps.append(
            Episode(
                episode=e,
                transitions=tuple(ts),
                stage_costs=[t.stage_cost for t in ts],
                terminated=True,
            )
        )
    return eps


def test_dpg_update__vessel_shapes__consistent_result_and_json_history() -> None:
    rng = np.random.default_rng(3)
    eps = vessel_batch(rng, 4)
    cfg = LearnerConfig(learning_rate=1e-2, trust_region=0.5)
    res = dpg_update(eps, THETA0, cfg)
    assert res.gradient.shape == (14,)
    assert res.gradient_norm == pytest.approx(np.linalg.norm(res.gradient))
    np.testing.assert_allclose(res.gradient, compatible_dpg_gradient(eps, res.advantage.solution))
    assert res.critic.solution.shape == (28,)
    assert np.linalg.norm(res.theta_after - res.theta_before) <= 0.5 + 1e-12
    assert np.all(res.theta_after >= np.array(cfg.theta_lower))
    assert (res.n_episodes, res.n_transitions, res.n_excluded) == (4, 120, 0)
    assert res.theta_versions == (1,)
    entry = json.loads(json.dumps(res.to_dict()))
    assert entry["theta_after"] == res.theta_after.tolist()
    assert np.isfinite(entry["critic_condition"]) and np.isfinite(entry["advantage_condition"])


def test_dpg_update__mixed_theta_versions__refused_unless_allowed() -> None:
    rng = np.random.default_rng(4)
    eps = vessel_batch(rng, 1, version=1) + vessel_batch(rng, 1, version=2)
    with pytest.raises(DpgError, match="theta versions"):
        dpg_update(eps, THETA0, LearnerConfig())
    res = dpg_update(eps, THETA0, LearnerConfig(allow_mixed_theta_versions=True))
    assert res.theta_versions == (1, 2)
