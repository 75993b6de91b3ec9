"""LSTD critic/advantage on small problems with exact answers (the statistical checks against
Lyapunov truth are in test_lq_benchmark.py)."""

from __future__ import annotations

import numpy as np
import pytest

from asv_learner.lstd import (
    Averaging,
    LstdError,
    compatible_features,
    lstd_advantage,
    lstd_critic,
)
from asv_learner.transitions import Episode, Transition


def one_hot(states: np.ndarray, n: int = 3) -> np.ndarray:
    """Tabular features: state i (stored in s[0]) -> e_i of R^n (0 for i >= n: only ever a
    terminal successor)."""
    idx = np.asarray(states)[:, 0].astype(int)
    return np.eye(max(n, int(idx.max()) + 1))[idx][:, :n]


def one_hot4(states: np.ndarray) -> np.ndarray:
    return one_hot(states, 4)


def chain_episode(e: int, costs: list[float], *, terminal_end: bool = True) -> Episode:
    """Deterministic chain 0 -> 1 -> ... with the given stage costs; ends terminal."""
    ts = []
    for k, cost in enumerate(costs):
        ts.append(
            Transition(
                episode=e,
                step=k,
                state=[float(k)],
                policy_action=[0.0],
                action=[0.0],
                stage_cost=cost,
                next_state=[float(k + 1)],
                policy_sensitivity=[[0.0]],
                terminal=terminal_end and k == len(costs) - 1,
            )
        )
    return Episode(episode=e, transitions=tuple(ts), stage_costs=costs, terminated=terminal_end)


@pytest.mark.parametrize("gamma", [1.0, 0.5])
def test_lstd_critic__tabular_chain__exact_discounted_cost_to_go(gamma: float) -> None:
    costs = [1.0, 2.0, 4.0]
    critic = lstd_critic([chain_episode(0, costs)], one_hot, gamma=gamma, ridge=0.0)
    # V(state k) = sum_{j >= k} gamma^(j-k) L_j, and the terminal successor contributes 0
    expected = [costs[0] + gamma * costs[1] + gamma**2 * costs[2], costs[1] + gamma * costs[2]]
    expected.append(costs[2])
    np.testing.assert_allclose(critic.solution, expected, rtol=1e-12)
    assert critic.n_transitions == 3 and critic.n_episodes == 1
    assert np.isfinite(critic.condition_number)


def test_lstd_critic__pooled_vs_per_episode__differ_as_documented() -> None:
    # Two chains with different costs over the same states: the pooled solve fits the average
    # Bellman equation, the per-episode mode averages the two exact solutions. On a tabular,
    # deterministic chain both coincide (the system is linear in the costs).
    eps = [chain_episode(0, [1.0, 1.0, 1.0]), chain_episode(1, [3.0, 0.0, 5.0])]
    pooled = lstd_critic(eps, one_hot, gamma=1.0, ridge=0.0)
    per = lstd_critic(eps, one_hot, gamma=1.0, ridge=0.0, averaging=Averaging.PER_EPISODE)
    np.testing.assert_allclose(pooled.solution, [5.5, 3.5, 3.0])
    np.testing.assert_allclose(per.solution, [5.5, 3.5, 3.0])
    assert len(per.condition_numbers) == 2 and len(pooled.condition_numbers) == 1
    # An episode that misses states: pooled, the others' data still fixes their values; the
    # per-episode average mixes in the lone episode's ridge-fixed zeros.
    short = chain_episode(2, [3.0])  # 0 -> end
    eps2 = [chain_episode(0, [1.0, 2.0, 3.0]), short]
    pooled2 = lstd_critic(eps2, one_hot, gamma=1.0, ridge=1e-12)
    per2 = lstd_critic(eps2, one_hot, gamma=1.0, ridge=1e-12, averaging="per_episode")
    # V(2) = 3, V(1) = 2 + 3, V(0) = mean of its two samples (1 + V(1)) and 3
    np.testing.assert_allclose(pooled2.solution, [4.5, 5.0, 3.0], rtol=1e-9)
    np.testing.assert_allclose(per2.solution, [(6.0 + 3.0) / 2, 5.0 / 2, 3.0 / 2], rtol=1e-9)
    assert per2.condition_number > 1e9  # and the report says so


def test_lstd_critic__ridge_and_errors() -> None:
    ep = chain_episode(0, [1.0, 2.0])
    with pytest.raises(LstdError, match="singular"):
        lstd_critic([ep], one_hot, gamma=1.0, ridge=0.0)  # state 2 never visited
    ridged = lstd_critic([ep], one_hot, gamma=1.0, ridge=1e-6)
    assert ridged.condition_number > 1e5
    with pytest.raises(LstdError, match="no transitions"):
        lstd_critic(
            [Episode(episode=0, transitions=(), stage_costs=[])], one_hot, gamma=1.0, ridge=1e-6
        )
    other = Transition(
        episode=1,
        step=0,
        state=[0.0, 0.0],
        policy_action=[0.0],
        action=[0.0],
        stage_cost=1.0,
        next_state=[0.0, 0.0],
        policy_sensitivity=[[0.0]],
        terminal=True,
    )
    with pytest.raises(LstdError, match="differ in shape"):
        lstd_critic(
            [ep, Episode(episode=1, transitions=(other,), stage_costs=[1.0])],
            lambda s: np.ones((len(s), 1)),
            gamma=1.0,
            ridge=1e-6,
        )
    with pytest.raises(ValueError, match="gamma"):
        lstd_critic([ep], one_hot, gamma=0.0, ridge=1e-6)
    with pytest.raises(ValueError, match="ridge"):
        lstd_critic([ep], one_hot, gamma=1.0, ridge=-1.0)


def test_lstd_critic__non_terminal_end_bootstraps() -> None:
    # a cut-off chain: the last transition bootstraps on V(next state) -- with a self-loop
    # state 3 of cost 1 and gamma 0.5, V(3) = 2, so V(2) = 4 + 0.5 * 2
    ep = chain_episode(0, [1.0, 2.0, 4.0], terminal_end=False)
    loop = Transition(
        episode=1,
        step=0,
        state=[3.0],
        policy_action=[0.0],
        action=[0.0],
        stage_cost=1.0,
        next_state=[3.0],
        policy_sensitivity=[[0.0]],
        terminal=False,
    )
    loop_ep = Episode(episode=1, transitions=(loop,), stage_costs=[1.0])
    v = lstd_critic([ep, loop_ep], one_hot4, gamma=0.5, ridge=0.0).solution
    np.testing.assert_allclose(v, [1 + 0.5 * 2 + 0.25 * 5, 2 + 0.5 * 5, 5.0, 2.0], rtol=1e-12)


def advantage_episode(psi_rows: np.ndarray, td_target: np.ndarray) -> Episode:
    """Transitions whose compatible features are psi_rows and whose TD error (with V = 0
    features) is td_target: sensitivity = psi (n_theta x 1), a - pi = 1."""
    ts = []
    for k, (psi, cost) in enumerate(zip(psi_rows, td_target, strict=True)):
        ts.append(
            Transition(
                episode=0,
                step=k,
                state=[0.0],
                policy_action=[0.5],
                action=[1.5],
                stage_cost=float(cost),
                next_state=[0.0],
                policy_sensitivity=np.asarray(psi)[:, None],
                terminal=False,
            )
        )
    return Episode(episode=0, transitions=tuple(ts), stage_costs=list(td_target))


def test_lstd_advantage__least_squares_of_td_error_on_psi() -> None:
    rng = np.random.default_rng(1)
    psi = rng.normal(size=(40, 3))
    w_true = np.array([0.5, -2.0, 1.0])
    target = psi @ w_true + 0.01 * rng.normal(size=40)
    ep = advantage_episode(psi, target)
    zero = lambda s: np.zeros((np.asarray(s).shape[0], 1))  # noqa: E731 - V = 0 baseline
    v0 = lstd_critic([ep], zero, gamma=1.0, ridge=1.0)  # v = 0: the TD error is L itself
    adv = lstd_advantage([ep], v0, zero, gamma=1.0, ridge=0.0)
    w_ls, *_ = np.linalg.lstsq(psi, target, rcond=None)
    np.testing.assert_allclose(adv.solution, w_ls, rtol=1e-10)
    np.testing.assert_allclose(compatible_features(ep.arrays), psi)


def test_lstd_advantage__no_exploration__w_fixed_by_ridge_and_reported() -> None:
    ts = tuple(
        Transition(
            episode=0,
            step=k,
            state=[float(k)],
            policy_action=[1.0],
            action=[1.0],
            stage_cost=1.0,
            next_state=[float(k + 1)],
            policy_sensitivity=[[1.0], [2.0]],
            terminal=False,
        )
        for k in range(5)
    )
    ep = Episode(episode=0, transitions=ts, stage_costs=[1.0] * 5)
    feats = lambda s: np.ones((np.asarray(s).shape[0], 1))  # noqa: E731
    critic = lstd_critic([ep], feats, gamma=0.9, ridge=0.0)
    adv = lstd_advantage([ep], critic, feats, gamma=0.9, ridge=1e-6)
    np.testing.assert_array_equal(adv.solution, [0.0, 0.0])
    assert adv.condition_number == pytest.approx(1.0)  # ridge * I only: Psi = 0
    with pytest.raises(LstdError, match="singular"):
        lstd_advantage([ep], critic, feats, gamma=0.9, ridge=0.0)
