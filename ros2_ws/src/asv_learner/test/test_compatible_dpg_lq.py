"""Issue 24 acceptance: the compatible DPG with anisotropic, state-dependent exploration on a
multi-input linear-quadratic system with an exact gradient.

x+ = A x + B a + w (3 states, 2 inputs), L = x'Qx + a'Ra, gamma = 1, the episode ends after
each step with probability 1 - p (terminal: Phi(s_K+1) = 0), x0 ~ N(0, I). Policy
pi_theta(x) = -K(theta) x, K(theta) = K0 + sum_i theta_i E_i with 3 parameters for the 6 gains
(grad_a Q is not in the span of grad_theta pi: the compatible fit is misspecified, so its
weighting matters). Exploration a = pi + e, e ~ N(0, Sigma(x)), Sigma(x) = s^2 (Cx)(Cx)' + eps^2 I:
anisotropic (its major axis follows Cx) and state-dependent, independent of theta.

Truth: E[a'Ra | x] and E[V(x+)] stay quadratic in x, so the exploring policy's value is
V(x) = x'Px + c with P = Q + K'RK + s^2 C'(R + p B'PB)C + p A_cl' P A_cl (a linear system in
vec P), c = (eps^2 tr R + p eps^2 tr B'PB + p s_w^2 tr P) / (1 - p); J = tr P + c and its
gradient by central differences of this closed form (h = 1e-6).

The old form (w fitted on Psi = grad pi e, times E[grad pi grad pi']) estimates
E[G G'] E[G Sigma G']^-1 E[G Sigma grad_a Q] and points elsewhere; the whitened form
(asv_learner.compatible_dpg) agrees. With Sigma = eps^2 I both forms are the same estimate.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from asv_learner.compatible_dpg import compatible_dpg
from asv_learner.dpg import compatible_dpg_gradient
from asv_learner.features import quadratic_features
from asv_learner.lstd import lstd_advantage, lstd_critic
from asv_learner.transitions import Episode, Transition

Array = NDArray[np.float64]

A = np.array([[0.6, 0.2, 0.0], [0.0, 0.5, 0.3], [0.1, 0.0, 0.4]])
B = np.array([[1.0, 0.0], [0.0, 0.5], [0.3, 1.0]])
Q = np.diag([1.0, 0.5, 0.8])
R = np.diag([0.3, 0.2])
K0 = np.array([[0.5, -0.1, 0.0], [0.2, 0.3, 0.3]])
E = np.array(
    [
        [[0.4, 1.8, -0.8], [2.5, -0.4, -0.1]],
        [[0.1, -1.8, 0.8], [-0.1, -0.1, -1.2]],
        [[1.6, 0.2, -1.1], [-1.6, -0.3, 0.0]],
    ]
)
C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
P_CONTINUE, S_W = 0.9, 0.03
THETA = np.zeros(3)
CAP = 300  # steps (p^300 ~ 2e-14: never reached)


def gains(theta: Array) -> Array:
    return K0 + np.einsum("i,ijk->jk", theta, E)


def cost(theta: Array, s: float, eps: float) -> float:
    """J(theta) of the exploring policy (module docstring)."""
    k = gains(theta)
    a_cl, bc, p = A - B @ k, B @ C, P_CONTINUE
    lhs = np.eye(9) - p * np.kron(a_cl.T, a_cl.T) - p * s**2 * np.kron(bc.T, bc.T)
    rhs = (Q + k.T @ R @ k + s**2 * C.T @ R @ C).reshape(-1, order="F")
    p_mat = np.linalg.solve(lhs, rhs).reshape(3, 3, order="F")
    c = (eps**2 * np.trace(R) + p * eps**2 * np.trace(B.T @ p_mat @ B)) / (1 - p)
    c += p * S_W**2 * np.trace(p_mat) / (1 - p)
    return float(np.trace(p_mat) + c)


def true_gradient(s: float, eps: float, h: float = 1e-6) -> Array:
    return np.array(
        [(cost(THETA + h * d, s, eps) - cost(THETA - h * d, s, eps)) / (2 * h) for d in np.eye(3)]
    )


def covariance(x: Array, s: float, eps: float) -> Array:
    u = x @ C.T
    return s**2 * np.einsum("ki,kj->kij", u, u) + eps**2 * np.eye(2)


def simulate(
    rng: np.random.Generator, n: int, s: float, eps: float
) -> tuple[list[Episode], list[Array]]:
    k = gains(THETA)
    x = rng.standard_normal((n, 3))
    alive = np.ones(n, dtype=bool)
    rows: list[list[tuple[Array, ...]]] = [[] for _ in range(n)]
    for _ in range(CAP):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        xs = x[idx]
        pi = -xs @ k.T
        cov = covariance(xs, s, eps)
        a = pi + np.einsum("kij,kj->ki", np.linalg.cholesky(cov), rng.standard_normal(pi.shape))
        stage = np.einsum("ki,ij,kj->k", xs, Q, xs) + np.einsum("ki,ij,kj->k", a, R, a)
        x_next = xs @ A.T + a @ B.T + S_W * rng.standard_normal(xs.shape)
        ends = rng.random(idx.size) > P_CONTINUE
        sens = -np.einsum("ijk,nk->nij", E, xs)  # grad_theta pi: (n, n_theta, n_a)
        for j, i in enumerate(idx):
            rows[i].append((xs[j], pi[j], a[j], stage[j], x_next[j], ends[j], sens[j], cov[j]))
        x[idx] = x_next
        alive[idx[ends]] = False
    episodes, covariances = [], []
    for i, rec in enumerate(rows):
        ts = tuple(
            Transition(
                episode=i,
                step=step,
                state=xs,
                policy_action=pi,
                action=a,
                stage_cost=float(c),
                next_state=xn,
                policy_sensitivity=g,
                terminal=bool(end),
            )
            for step, (xs, pi, a, c, xn, end, g, _) in enumerate(rec)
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
        covariances.append(np.array([r[-1] for r in rec]))
    return episodes, covariances


def old_form(episodes: list[Episode]) -> Array:
    critic = lstd_critic(episodes, quadratic_features, gamma=1.0, ridge=1e-9)
    adv = lstd_advantage(episodes, critic, quadratic_features, gamma=1.0, ridge=1e-9)
    return compatible_dpg_gradient(episodes, adv.solution)


def cosine(a: Array, b: Array) -> float:
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


S_MAJOR, EPS = 0.3, 0.15  # std along Cx per unit |Cx|, and the isotropic floor
EPISODES = 8000  # ~80k transitions


@pytest.fixture(scope="module")
def anisotropic() -> tuple[list[Episode], list[Array]]:
    return simulate(np.random.default_rng(11), EPISODES, S_MAJOR, EPS)


def test_old_form__anisotropic_exploration__is_biased(
    anisotropic: tuple[list[Episode], list[Array]],
) -> None:
    episodes, _ = anisotropic
    truth = true_gradient(S_MAJOR, EPS)
    c = cosine(old_form(episodes), truth)
    print(f"old form: cosine {c:.3f} against the exact gradient, {EPISODES} episodes")
    assert c < 0.8


def test_whitened_form__anisotropic_exploration__agrees_with_exact_gradient(
    anisotropic: tuple[list[Episode], list[Array]],
) -> None:
    episodes, covs = anisotropic
    truth = true_gradient(S_MAJOR, EPS)
    res = compatible_dpg(episodes, quadratic_features, covariances=covs, ridge=1e-12)
    c = cosine(res.gradient, truth)
    ratio = float(np.linalg.norm(res.gradient) / np.linalg.norm(truth))
    print(f"whitened: cosine {c:.4f}, length ratio {ratio:.3f}, {EPISODES} episodes")
    assert c >= 0.99
    assert 0.8 < ratio < 1.25
    # the natural gradient is w, and the metric maps it to the gradient
    np.testing.assert_allclose(res.metric @ res.natural_gradient, res.gradient, rtol=1e-10)
    # the Monte-Carlo target estimates the same gradient (a larger spread: a looser bound)
    mc = compatible_dpg(
        episodes, quadratic_features, covariances=covs, ridge=1e-12, critic_target="monte_carlo"
    )
    assert cosine(mc.gradient, truth) >= 0.97


def test_isotropic_exploration__both_forms_are_one_estimate() -> None:
    episodes, covs = simulate(np.random.default_rng(5), 400, 0.0, EPS)
    whitened = compatible_dpg(episodes, quadratic_features, covariances=covs, ridge=0.0)
    paper = compatible_dpg(episodes, quadratic_features, form="paper", ridge=0.0)
    np.testing.assert_allclose(whitened.gradient, paper.gradient, rtol=1e-8)
    np.testing.assert_allclose(paper.gradient, old_form(episodes), rtol=1e-4)
