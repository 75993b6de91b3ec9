"""Issue 24 units: the gaussian exploration's known covariance, the config options, the
estimator's refusal of exploration it cannot whiten, and the Monte-Carlo target's returns."""

from __future__ import annotations

import numpy as np
import pytest

from asv_learner.compatible_dpg import returns_to_go
from asv_learner.config import ConfigError, LearnerConfig
from asv_learner.transitions import Episode, Transition
from asv_model.vessel import load_vessel
from asv_mpc_controller.exploration import (
    Exploration,
    ExplorationConfig,
    exploration_covariance,
    project_action,
)

VESSEL = load_vessel(None)
GAUSSIAN = ExplorationConfig(enabled=True, space="gaussian", std_fraction=0.05, angle_std=0.1)
# tunnel 20 N, starboard azimuth 80 N pointing ahead-starboard, port azimuth idle
PI = np.array([20.0, 60.0, -50.0, 0.0, 0.0])


def test_gaussian_exploration__samples_have_the_stated_covariance_and_stay_admissible() -> None:
    ex = Exploration(VESSEL, "cartesian", GAUSSIAN)
    ex.start_episode(seed=3)
    samples = np.array([ex.apply(PI) - PI for _ in range(20000)])
    cov = exploration_covariance(VESSEL, "cartesian", GAUSSIAN, PI)
    np.testing.assert_allclose(
        samples.mean(axis=0), 0.0, atol=4 * np.sqrt(np.diag(cov).max() / 2e4)
    )
    np.testing.assert_allclose(np.cov(samples.T), cov, atol=0.05 * cov.max())
    assert ex.stats["steps"] == 20000 and ex.stats["projected"] == 0
    assert np.all(samples[:, 3:] == 0.0)  # the idle azimuth is not explored
    # anisotropic: radial std 10 N (5 % of 200 N), tangential 0.1 rad * 78 N, one shrink factor
    block = cov[1:3, 1:3]
    radial = PI[1:3] / np.linalg.norm(PI[1:3])
    tangential = np.array([-radial[1], radial[0]])
    ratio = np.sqrt(radial @ block @ radial / (tangential @ block @ tangential))
    assert ratio == pytest.approx(10.0 / (0.1 * np.linalg.norm(PI[1:3])), rel=1e-9)


def test_gaussian_exploration__std_shrinks_to_the_margin_near_a_bound() -> None:
    near = np.array([99.0, 0.0, 0.0, 0.0, 0.0])  # tunnel 1 N from its bound
    cov = exploration_covariance(VESSEL, "cartesian", GAUSSIAN, near)
    assert np.sqrt(cov[0, 0]) == pytest.approx(1.0 / GAUSSIAN.margin)
    ex = Exploration(VESSEL, "cartesian", GAUSSIAN)
    ex.start_episode(seed=1)
    draws = np.array([ex.apply(near) for _ in range(5000)])
    assert np.all(draws[:, 0] <= 100.0)
    assert ex.stats["projected"] <= 5  # P(leave) = P(|z| > 4) one-sided ~ 3e-5 per draw
    batch = exploration_covariance(VESSEL, "cartesian", GAUSSIAN, np.stack([PI, near]))
    assert batch.shape == (2, 5, 5)
    np.testing.assert_array_equal(project_action(VESSEL, "cartesian", PI), PI)


def test_physical_exploration__counts_its_clipping() -> None:
    ex = Exploration(VESSEL, "cartesian", ExplorationConfig(enabled=True))
    ex.start_episode(seed=2)
    low = np.array([0.0, 2.0, 0.0, 0.0, 2.0])  # azimuths at 2 N: thrust noise clips at 0
    for _ in range(200):
        ex.apply(low)
    assert ex.stats["steps"] == 200 and ex.stats["clipped"] > 50


def test_config__whitened_needs_gaussian_white_noise_and_options_round_trip() -> None:
    with pytest.raises(ConfigError, match=r"^exploration\.space"):
        LearnerConfig(dpg_form="whitened")
    with pytest.raises(ConfigError, match=r"^exploration\.correlation_time"):
        LearnerConfig(
            dpg_form="whitened",
            exploration=ExplorationConfig(space="gaussian", correlation_time=2.0),
        )
    with pytest.raises(ConfigError, match="^dpg_step: no longer a value; use .*step_rule"):
        LearnerConfig(dpg_step="trust_region")  # the trust region is the step rule's
    with pytest.raises(ConfigError, match="^critic_target"):
        LearnerConfig.from_dict({"critic_target": "td0"})
    with pytest.raises(ConfigError, match=r"exploration\.margin"):
        LearnerConfig.from_dict({"exploration": {"margin": 0.0}})
    cfg = LearnerConfig.from_dict(
        {
            "dpg_form": "whitened",
            "exploration": {"space": "gaussian"},
            "critic_target": "monte_carlo",
            "dpg_step": "natural",
        }
    )
    assert LearnerConfig.from_dict(cfg.to_dict()) == cfg
    assert LearnerConfig().exploration == ExplorationConfig()  # one default


def test_returns_to_go__sum_the_remaining_costs_at_each_transition_step() -> None:
    costs = [1.0, 2.0, 3.0, 4.0]
    ts = tuple(
        Transition(
            episode=0,
            step=k,
            state=np.zeros(2),
            policy_action=np.zeros(1),
            action=np.zeros(1),
            stage_cost=costs[k],
            next_state=np.zeros(2),
            policy_sensitivity=np.zeros((1, 1)),
            terminal=k == 3,
        )
        for k in (0, 2, 3)  # step 1 excluded (no transition), its cost still counts
    )
    ep = Episode(episode=0, transitions=ts, stage_costs=costs, terminated=True)
    np.testing.assert_allclose(returns_to_go(ep, 1.0), [10.0, 7.0, 4.0])
    np.testing.assert_allclose(returns_to_go(ep, 0.5), [1 + 1 + 0.75 + 0.5, 3 + 2, 4.0])
