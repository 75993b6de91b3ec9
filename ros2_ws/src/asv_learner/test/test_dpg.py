"""The paper's compatible DPG gradient (eq. new_theta) and the lstd_dpg estimate built from
it (LSTD critic and compatible weights, Algorithm 1), on synthetic vessel-shaped episodes."""

from __future__ import annotations

import numpy as np
import pytest

from asv_learner.compatible_dpg import compatible_dpg
from asv_learner.config import LearnerConfig
from asv_learner.dpg import DpgError, compatible_dpg_gradient, feature_map_from_config
from asv_learner.estimators import LstdDpgEstimator
from asv_learner.experiment import StepRule
from asv_learner.lstd import lstd_advantage, lstd_critic
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.transitions import Episode, Transition
from asv_mpc_controller.theta import (
    DEFAULT_COORDINATES,
    THETA_0,
    THETA_LOWER,
    THETA_UPPER,
    ThetaCoordinates,
    theta_scale,
)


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


def outcomes_of(episodes: list[Episode]) -> tuple[list[EpisodeSpec], list[EpisodeOutcome]]:
    """What the runner returns for an lstd_dpg batch at theta_0 with these episodes."""
    specs = [EpisodeSpec(tuple(THETA_0), i, transitions=True) for i in range(len(episodes))]
    outcomes = [
        EpisodeOutcome(
            spec=spec,
            cost=float(sum(ep.stage_costs)),
            steps=len(ep.transitions),
            docked=True,
            truncated=False,
            min_clearance=1.2,
            docking_steps_outside_s=0,
            solver_failures=0,
            cost_terms={},
            docking_steps=0,
            wall_time=0.0,
            episode=ep,
        )
        for spec, ep in zip(specs, episodes, strict=True)
    ]
    return specs, outcomes


@pytest.mark.parametrize(
    "coordinates", [DEFAULT_COORDINATES, ThetaCoordinates(theta_scale(2.0, 0.5))]
)
def test_lstd_dpg__vessel_shapes__the_compatible_gradient_of_the_lstd_weights(
    coordinates: ThetaCoordinates,
) -> None:
    rng = np.random.default_rng(3)
    eps = vessel_batch(rng, 4)
    cfg = LearnerConfig()
    specs, outcomes = outcomes_of(eps)
    est = LstdDpgEstimator(episodes=4, config=cfg).estimate(THETA_0, specs, outcomes, coordinates)
    # Algorithm 1 on the same episodes: v (eq. lstdq_1), w (eq. lstdq_2), eq. new_theta
    phi = feature_map_from_config(cfg)
    critic = lstd_critic(eps, phi, gamma=cfg.gamma, ridge=cfg.ridge, averaging=cfg.averaging)
    advantage = lstd_advantage(
        eps, critic, phi, gamma=cfg.gamma, ridge=cfg.ridge, averaging=cfg.averaging
    )
    assert critic.solution.shape == (28,) and advantage.solution.shape == (14,)
    assert (critic.n_episodes, critic.n_transitions) == (4, 120)
    grad_theta = compatible_dpg_gradient(eps, advantage.solution)
    assert est.gradient.shape == (14,) and not est.natural
    np.testing.assert_allclose(est.gradient, grad_theta * coordinates.scale, rtol=1e-12)
    np.testing.assert_allclose(est.gradient_theta, grad_theta, rtol=1e-12)
    assert est.details["critic_condition"] == critic.condition_number
    assert est.details["advantage_condition"] == advantage.condition_number
    assert est.batch_cost == pytest.approx(np.mean([o.cost for o in outcomes]))
    # the loop's step from it: within the trust region and theta's box
    dz, _ = StepRule().step(est.gradient, coordinates)
    after = coordinates.moved(THETA_0, dz)
    assert np.linalg.norm(dz) <= StepRule().trust_region + 1e-12
    assert np.all(after >= THETA_LOWER) and np.all(after <= THETA_UPPER)


def test_lstd_dpg__natural__the_estimate_is_w_and_says_so() -> None:
    rng = np.random.default_rng(4)
    eps = vessel_batch(rng, 3)
    cfg = LearnerConfig(dpg_step="natural")
    specs, outcomes = outcomes_of(eps)
    est = LstdDpgEstimator(episodes=3, config=cfg).estimate(THETA_0, specs, outcomes)
    res = compatible_dpg(
        eps,
        feature_map_from_config(cfg),
        form="paper",
        ridge=1e-9,
        critic_ridge=cfg.ridge,
        scale=DEFAULT_COORDINATES.scale,
    )
    assert est.natural and est.details["dpg_step"] == "natural"
    np.testing.assert_array_equal(est.gradient, res.natural_gradient)
    np.testing.assert_array_equal(est.details["gradient"], res.gradient)


def test_compatible_dpg_gradient__refuses_no_transitions_and_a_wrong_w() -> None:
    empty = Episode(episode=0, transitions=(), stage_costs=[1.0], terminated=True)
    with pytest.raises(DpgError, match="no transitions"):
        compatible_dpg_gradient([empty], np.zeros(14))
    eps = vessel_batch(np.random.default_rng(5), 1)
    with pytest.raises(DpgError, match="w has 3 entries"):
        compatible_dpg_gradient(eps, np.zeros(3))
