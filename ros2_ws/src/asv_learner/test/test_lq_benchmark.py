"""LSTD critic and compatible DPG gradient against closed-form linear-quadratic truth.

Benchmark: x+ = A x + B u + w, w ~ N(0, W), stage cost L = x'Qx + u'Ru, linear policy
pi_theta(x) = -theta' x (theta in R^2, one input), applied action a = pi + e, e ~ N(0, s_e^2).
After every step the episode terminates with probability 1 - p (the transition is terminal:
Phi(s_{k+1}) = 0), so episodes are finite and, with learner discount gamma, the value is the
gamma*p-discounted infinite-horizon value:

    V(x) = x'Px + c,  P = (Q + theta R theta') + gamma p A_cl' P A_cl  (discrete Lyapunov),
    c = (R s_e^2 + gamma p (s_e^2 B'PB + tr(PW))) / (1 - gamma p),   A_cl = A - B theta'.

Truth comes from scipy.linalg.solve_discrete_lyapunov; tolerances come from the sample: a
cluster (per-episode) sandwich covariance for v, replicate batches for the gradient.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.stats as st
from numpy.typing import NDArray

from asv_learner.dpg import compatible_dpg_gradient
from asv_learner.features import StateFeatures, StateNormalizer, quadratic_features
from asv_learner.lstd import Averaging, LstdSolution, lstd_advantage, lstd_critic
from asv_learner.transitions import Episode, Transition

Array = NDArray[np.float64]

A = np.array([[0.9, 0.3], [0.0, 0.8]])
B = np.array([[0.0], [0.6]])
Q = np.diag([1.0, 0.5])
R = np.array([[0.2]])
S0 = np.eye(2)  # x0 ~ N(0, S0)
CAP = 400  # step cap (never reached in practice: p^400 ~ 1e-9); a capped end bootstraps


def lyapunov_value(
    theta: Array, p: float, gamma: float, s_e: float, s_w: float
) -> tuple[Array, float]:
    """(P, c) of V(x) = x'Px + c for the exploring policy -theta'x + e (see module doc)."""
    k = np.atleast_2d(theta)
    a_cl = A - B @ k
    discount = gamma * p
    p_mat = sla.solve_discrete_lyapunov(np.sqrt(discount) * a_cl.T, Q + k.T @ R @ k)
    noise = s_e**2 * (B.T @ p_mat @ B)[0, 0] + s_w**2 * np.trace(p_mat)
    c = (R[0, 0] * s_e**2 + discount * noise) / (1.0 - discount)
    return p_mat, float(c)


def performance(theta: Array, p: float, s_e: float, s_w: float) -> float:
    """J(theta) = E[sum_k L_k] (eq. J, gamma = 1) from x0 ~ N(0, S0)."""
    p_mat, c = lyapunov_value(theta, p, 1.0, s_e, s_w)
    return float(np.trace(p_mat @ S0) + c)


def simulate(
    rng: np.random.Generator, theta: Array, n_episodes: int, p: float, s_e: float, s_w: float
) -> list[Episode]:
    """Episodes of the benchmark as Transition/Episode objects (the learner's input)."""
    x = rng.multivariate_normal(np.zeros(2), S0, size=n_episodes)
    alive = np.ones(n_episodes, dtype=bool)
    records: list[list[tuple[Array, ...]]] = [[] for _ in range(n_episodes)]
    for _ in range(CAP):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        xs = x[idx]
        pi = -(xs @ theta)[:, None]
        a = pi + s_e * rng.standard_normal((idx.size, 1))
        cost = np.einsum("ki,ij,kj->k", xs, Q, xs) + R[0, 0] * a[:, 0] ** 2
        x_next = xs @ A.T + a @ B.T + s_w * rng.standard_normal(xs.shape)
        ends = rng.random(idx.size) > p
        for j, i in enumerate(idx):
            records[i].append((xs[j], pi[j], a[j], cost[j], x_next[j], ends[j]))
        x[idx] = x_next
        alive[idx[ends]] = False
    episodes = []
    for i, rec in enumerate(records):
        ts = tuple(
            Transition(
                episode=i,
                step=k,
                state=s,
                policy_action=pi,
                action=a,
                stage_cost=cost,
                next_state=s_next,
                policy_sensitivity=-s[:, None],  # grad_theta (-theta'x) = -x, (n_theta, n_a)
                terminal=bool(end),
            )
            for k, (s, pi, a, cost, s_next, end) in enumerate(rec)
        )
        episodes.append(
            Episode(
                episode=i,
                transitions=ts,
                stage_costs=[t.stage_cost for t in ts],
                terminated=ts[-1].terminal,
                truncated=not ts[-1].terminal,
            )
        )
    return episodes


def true_v(feature_map: Callable[[Array], Array], p_mat: Array, c: float) -> Array:
    """Exact v with Phi(x)'v = x'Px + c: V lies in the span of the quadratic features, so a
    least-squares fit on random points recovers it exactly."""
    xs = np.random.default_rng(123).normal(scale=3.0, size=(200, 2))
    values = np.einsum("ki,ij,kj->k", xs, p_mat, xs) + c
    v, *_ = np.linalg.lstsq(feature_map(xs), values, rcond=None)
    return v


def sandwich_covariance(
    episodes: list[Episode], feature_map: Callable[[Array], Array], v: Array, gamma: float
) -> Array:
    """Covariance of the pooled LSTD v: A^-1 (sum_i g_i g_i') A^-T with per-episode scores
    g_i = b_i - A_i v (episodes are independent; transitions within one are not)."""
    a_sum = np.zeros((v.size, v.size))
    scores = []
    for e in episodes:
        for_phi = np.array([t.state for t in e.transitions])
        nxt = np.array([t.next_state for t in e.transitions])
        end = np.array([t.terminal for t in e.transitions])
        cost = np.array([t.stage_cost for t in e.transitions])
        phi = feature_map(for_phi)
        phi_next = feature_map(nxt) * (~end)[:, None]
        a_i = phi.T @ (phi - gamma * phi_next)
        a_sum += a_i
        scores.append(phi.T @ cost - a_i @ v)
    g = np.array(scores)
    a_inv = np.linalg.inv(a_sum)
    return a_inv @ (g.T @ g) @ a_inv.T


def mahalanobis2(diff: Array, cov: Array) -> float:
    return float(diff @ np.linalg.solve(cov, diff))


# ---- LSTD critic vs Lyapunov ----------------------------------------------------------------

CRITIC_THETA = np.array([0.2, 0.5])
CRITIC_P, CRITIC_SE, CRITIC_SW = 0.95, 0.3, 0.3
CHI2_999 = float(st.chi2.ppf(0.999, df=6))  # 6 features for 2 states


@pytest.fixture(scope="module")
def critic_episodes() -> list[Episode]:
    rng = np.random.default_rng(2024)
    return simulate(rng, CRITIC_THETA, 4000, CRITIC_P, CRITIC_SE, CRITIC_SW)


@pytest.mark.slow
@pytest.mark.parametrize("gamma, wrong_gamma", [(1.0, 0.9), (0.9, 1.0)])
def test_lstd_critic__matches_lyapunov_value__within_sampling_error(
    critic_episodes: list[Episode], gamma: float, wrong_gamma: float
) -> None:
    # a non-trivial fixed normalisation, as in the vessel config
    phi = StateFeatures(StateNormalizer(offset=[0.5, -0.2], scale=[2.0, 0.5]))
    critic = lstd_critic(critic_episodes, phi, gamma=gamma, ridge=0.0)
    v_hat = critic.solution
    p_mat, c = lyapunov_value(CRITIC_THETA, CRITIC_P, gamma, CRITIC_SE, CRITIC_SW)
    v_star = true_v(phi, p_mat, c)
    cov = sandwich_covariance(critic_episodes, phi, v_hat, gamma)
    d2 = mahalanobis2(v_hat - v_star, cov)
    assert d2 < CHI2_999, f"LSTD v off the Lyapunov truth: d2 = {d2:.1f} >= {CHI2_999:.1f}"

    # The values themselves, on a grid, within 5 standard errors (and the errors are small).
    grid = np.array([[x1, x2] for x1 in (-2.0, 0.0, 2.0) for x2 in (-1.0, 0.0, 1.0)])
    values = np.einsum("ki,ij,kj->k", grid, p_mat, grid) + c
    phi_grid = phi(grid)
    se = np.sqrt(np.einsum("ki,ij,kj->k", phi_grid, cov, phi_grid))
    assert np.all(np.abs(phi_grid @ v_hat - values) < 5.0 * se)
    assert np.all(se < 0.05 * np.abs(values))  # the test has resolution

    # Sanity: the same check rejects a misapplied gamma, both ways round.
    wrong = lstd_critic(critic_episodes, phi, gamma=wrong_gamma, ridge=0.0).solution
    assert mahalanobis2(wrong - v_star, cov) > CHI2_999
    p_w, c_w = lyapunov_value(CRITIC_THETA, CRITIC_P, wrong_gamma, CRITIC_SE, CRITIC_SW)
    assert mahalanobis2(v_hat - true_v(phi, p_w, c_w), cov) > CHI2_999


def test_lstd_critic__ignoring_terminal_flag__is_detected(
    critic_episodes: list[Episode],
) -> None:
    # gamma = 1: only termination discounts; dropping Phi(s_K+1) = 0 must break the match.
    gamma = 1.0
    p_mat, c = lyapunov_value(CRITIC_THETA, CRITIC_P, gamma, CRITIC_SE, CRITIC_SW)
    v_star = true_v(quadratic_features, p_mat, c)
    no_terminal = [
        Episode(
            episode=e.episode,
            transitions=tuple(
                Transition(
                    episode=t.episode,
                    step=t.step,
                    state=t.state,
                    policy_action=t.policy_action,
                    action=t.action,
                    stage_cost=t.stage_cost,
                    next_state=t.next_state,
                    policy_sensitivity=t.policy_sensitivity,
                    terminal=False,
                )
                for t in e.transitions
            ),
            stage_costs=e.stage_costs,
        )
        for e in critic_episodes[:300]
    ]
    with_terminal = critic_episodes[:300]
    v_ok = lstd_critic(with_terminal, quadratic_features, gamma=gamma, ridge=0.0).solution
    cov = sandwich_covariance(with_terminal, quadratic_features, v_ok, gamma)
    assert mahalanobis2(v_ok - v_star, cov) < CHI2_999
    v_bad = lstd_critic(no_terminal, quadratic_features, gamma=gamma, ridge=1e-6).solution
    assert mahalanobis2(v_bad - v_star, cov) > CHI2_999


def test_lstd_critic__per_episode_average__is_the_mean_of_single_solves_and_biased_here(
    critic_episodes: list[Episode],
) -> None:
    gamma, ridge = 0.9, 1e-6
    subset = critic_episodes[:200]
    per = lstd_critic(
        subset, quadratic_features, gamma=gamma, ridge=ridge, averaging=Averaging.PER_EPISODE
    )
    singles = [
        lstd_critic([e], quadratic_features, gamma=gamma, ridge=ridge).solution for e in subset
    ]
    np.testing.assert_allclose(per.solution, np.mean(singles, axis=0), rtol=1e-12, atol=1e-12)
    assert len(per.condition_numbers) == len(subset)
    assert per.condition_number == max(per.condition_numbers)

    # The documented reason for the pooled default: on short episodes the per-episode average
    # misses the truth that the pooled estimate (same data) matches.
    p_mat, c = lyapunov_value(CRITIC_THETA, CRITIC_P, gamma, CRITIC_SE, CRITIC_SW)
    v_star = true_v(quadratic_features, p_mat, c)
    pooled = lstd_critic(critic_episodes, quadratic_features, gamma=gamma, ridge=ridge)
    cov = sandwich_covariance(critic_episodes, quadratic_features, pooled.solution, gamma)
    per_all = lstd_critic(
        critic_episodes,
        quadratic_features,
        gamma=gamma,
        ridge=ridge,
        averaging=Averaging.PER_EPISODE,
    )
    assert mahalanobis2(pooled.solution - v_star, cov) < CHI2_999
    assert mahalanobis2(per_all.solution - v_star, cov) > 10 * CHI2_999
    assert per_all.condition_number > 1e3 * pooled.condition_number


def exact_w(theta: Array, p: float, gamma: float) -> Array:
    """w with grad_theta pi' w = grad_a Q(x, pi(x)) for all x: with grad_theta pi = -x and
    grad_a Q = [-2 R theta' + 2 gamma p B'P A_cl] x, w = -(that row)'."""
    p_mat, _ = lyapunov_value(theta, p, gamma, 0.0, 0.0)  # P does not depend on the noise
    a_cl = A - B @ np.atleast_2d(theta)
    row = -2.0 * R @ np.atleast_2d(theta) + 2.0 * gamma * p * B.T @ p_mat @ a_cl
    return -row.reshape(-1)


@pytest.mark.parametrize("gamma, wrong_gamma", [(1.0, 0.9), (0.6, 1.0)])
def test_lstd_advantage__w_matches_exact_action_gradient__within_standard_error(
    critic_episodes: list[Episode], gamma: float, wrong_gamma: float
) -> None:
    def w_of(episodes: list[Episode], g: float) -> Array:
        critic = lstd_critic(episodes, quadratic_features, gamma=g, ridge=0.0)
        return lstd_advantage(episodes, critic, quadratic_features, gamma=g, ridge=0.0).solution

    w_hat = w_of(critic_episodes, gamma)
    n_groups = 20
    groups = [critic_episodes[i::n_groups] for i in range(n_groups)]
    cov = np.cov(np.array([w_of(g, gamma) for g in groups]).T) / n_groups
    # Hotelling T^2 bound at 0.999 for a 2-vector with a covariance from 20 replicates
    t2_bound = 2 * (n_groups - 1) / (n_groups - 2) * float(st.f.ppf(0.999, 2, n_groups - 2))
    w_star = exact_w(CRITIC_THETA, CRITIC_P, gamma)
    t2 = mahalanobis2(w_hat - w_star, cov)
    assert t2 < t2_bound, f"w {w_hat} vs exact {w_star}: T2 = {t2:.1f} >= {t2_bound:.1f}"
    # Sanity: gamma misapplied in the TD error (or in the truth) is rejected.
    assert mahalanobis2(w_of(critic_episodes, wrong_gamma) - w_star, cov) > t2_bound
    assert mahalanobis2(w_hat - exact_w(CRITIC_THETA, CRITIC_P, wrong_gamma), cov) > t2_bound


# ---- compatible DPG gradient vs finite differences of J ------------------------------------

DPG_THETA = np.array([1.0, 0.0])
DPG_P, DPG_SE, DPG_SW = 0.8, 0.2, 0.1
REPLICATES, EPISODES_PER_REPLICATE = 20, 500


def fd_gradient(f: Callable[[Array], float], theta: Array, h: float = 1e-5) -> Array:
    return np.array([(f(theta + h * e) - f(theta - h * e)) / (2.0 * h) for e in np.eye(2)])


def dpg_estimate(episodes: list[Episode]) -> tuple[Array, LstdSolution]:
    critic = lstd_critic(episodes, quadratic_features, gamma=1.0, ridge=1e-9)
    adv = lstd_advantage(episodes, critic, quadratic_features, gamma=1.0, ridge=1e-9)
    return compatible_dpg_gradient(episodes, adv.solution), adv


@pytest.mark.slow
def test_compatible_dpg_gradient__matches_finite_difference_of_j__within_standard_error() -> None:
    rng = np.random.default_rng(7)
    groups = [
        simulate(rng, DPG_THETA, EPISODES_PER_REPLICATE, DPG_P, DPG_SE, DPG_SW)
        for _ in range(REPLICATES)
    ]
    # The estimate uses all m = REPLICATES * EPISODES_PER_REPLICATE episodes (pooled LSTD);
    # its standard error is the spread of the independent replicate estimates / sqrt(R)
    # (first-order equal; a delete-one-group jackknife gave the same figures).
    mean, adv = dpg_estimate([e for g in groups for e in g])
    assert np.isfinite(adv.condition_number)
    replicates = np.array([dpg_estimate(g)[0] for g in groups])
    se = replicates.std(axis=0, ddof=1) / np.sqrt(REPLICATES)

    # Truth: central differences of the closed-form J of the deterministic policy.
    fd = fd_gradient(lambda t: performance(t, DPG_P, 0.0, DPG_SW), DPG_THETA)
    # Exploration changes the state distribution by O(s_e^2); the benchmark is set up so
    # that this systematic part (exact, from the exploring policy's J) is well below the
    # statistical error -- the tolerance below is statistical only.
    fd_explore = fd_gradient(lambda t: performance(t, DPG_P, DPG_SE, DPG_SW), DPG_THETA)
    assert np.all(np.abs(fd_explore - fd) < 0.5 * se)
    # The test has power: a zero or sign-flipped gradient would fail it.
    assert np.all(np.abs(fd) > 5.0 * se)

    z = (mean - fd) / se
    assert np.all(np.abs(z) < 4.0), f"DPG gradient {mean} vs FD {fd}, z = {z}"
