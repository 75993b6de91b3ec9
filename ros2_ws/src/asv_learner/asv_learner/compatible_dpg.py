"""Compatible DPG with the exploration actually used (issue 24), and its critic-target options.

The paper's form (eqs. ``Q_w``, ``lstdq_2``, ``new_theta``) fits w on Psi_k = G_k e_k, with
G_k = grad_theta pi(s_k) (n_theta x n_a) and e_k = a_k - pi(s_k) the applied perturbation, and
steps along E_m sum_k G_k G_k^T w. With e_k ~ N(0, Sigma_k) the least-squares w estimates
(E[G Sigma G^T])^-1 E[G Sigma grad_a Q] to first order, so the product with E[G G^T] is the
deterministic policy gradient E[G grad_a Q] only when Sigma_k is proportional to I (or the
compatible approximation is exact). The exploration of the mission is anisotropic and
state-dependent, so this module offers the whitened form:

    Psi_k = G_k P_k e_k,  P_k = Sigma_k^+   (pseudo-inverse: a coordinate not explored drops)
    w     = (mean_k Psi_k Psi_k^T + lambda I)^-1 mean_k Psi_k delta_k
    M_k   = G_k P_k G_k^T,  gradient = (1/m) sum_k M_k w,  natural gradient = w

Psi_k is the score grad_theta log N(a_k; pi(s_k), Sigma_k) of the Gaussian exploring policy, so
mean_k Psi_k delta_k is its (stochastic) policy gradient per transition and, as Sigma -> 0,
E[G grad_a Q]; the metric (1/m) sum_k M_k is the Fisher information of the m trajectories, so
w is the natural gradient and F w the gradient itself (exactly mean Psi delta * N/m without the
ridge). Sigma_k must not depend on theta other than through the recorded pi(s_k) (a term
d Sigma / d theta of the score is left out; it vanishes where the margin does not bind).

delta_k, the advantage target (``critic_target``):

- ``lstd`` (the paper's, eq. ``lstdq_1``): v by LSTD, delta_k = L_k + gamma V_v(s_k+1) - V_v(s_k),
  V_v(s_K+1) = 0 on a terminal transition;
- ``monte_carlo``: delta_k = G_k^ret - V_v(s_k) with the episode's return-to-go
  G_k^ret = sum_{j >= k} gamma^(j-k) L_j (the recorded episode, truncation cost included) and
  V_v the least-squares fit of G^ret on Phi (a baseline only: any V_v leaves the whitened
  estimate unbiased, the fit lowers its variance).

lambda = ridge * trace(A) / n_theta (relative: the same meaning in any units of theta).
``scale`` expresses everything in theta's normalised coordinates z = theta / scale.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asv_learner.lstd import FeatureMap, LstdError, lstd_critic
from asv_learner.transitions import Episode, EpisodeArrays

FloatArray = NDArray[np.float64]


class DpgForm(str, Enum):
    """Which compatible features and metric (module docstring)."""

    PAPER = "paper"  # Psi = G e, metric G G^T (eqs. Q_w, new_theta)
    WHITENED = "whitened"  # Psi = G Sigma^+ e, metric G Sigma^+ G^T


class CriticTarget(str, Enum):
    """The advantage target delta_k (module docstring)."""

    LSTD = "lstd"
    MONTE_CARLO = "monte_carlo"


@dataclass(frozen=True, eq=False)
class CompatibleDpgResult:
    gradient: FloatArray  # (1/m) sum_k M_k w
    natural_gradient: FloatArray  # w (the natural gradient for the trajectories' Fisher metric)
    metric: FloatArray  # (1/m) sum_k M_k
    v: FloatArray  # the baseline's weights
    advantage_condition: float
    critic_condition: float
    n_episodes: int
    n_transitions: int
    form: DpgForm
    critic_target: CriticTarget


def returns_to_go(episode: Episode, gamma: float) -> FloatArray:
    """G_k = sum_{j >= k} gamma^(j - k) L_j at each usable transition's step k."""
    costs = np.asarray(episode.stage_costs, dtype=float)
    steps = np.array([t.step for t in episode.transitions], dtype=int)
    if steps.size and (steps.min() < 0 or steps.max() >= costs.size):
        raise LstdError(f"episode {episode.episode}: transition steps outside its stage costs")
    tail = costs[steps.min() :] if steps.size else costs[:0]
    if not np.all(np.isfinite(tail)):
        raise LstdError(f"episode {episode.episode}: a stage cost is missing (NaN)")
    g = np.zeros(costs.size + 1)
    for j in range(costs.size - 1, -1, -1):
        g[j] = (costs[j] if np.isfinite(costs[j]) else 0.0) + gamma * g[j + 1]
    return g[steps]


def _precisions(covariance: FloatArray, rcond: float = 1e-9) -> FloatArray:
    """Sigma_k^+ for a batch (K, n_a, n_a) of symmetric PSD covariances."""
    vals, vecs = np.linalg.eigh(covariance)
    top = np.max(vals, axis=1, keepdims=True)
    inv = np.where(vals > rcond * np.maximum(top, 1e-300), 1.0 / np.where(vals > 0, vals, 1.0), 0.0)
    return np.einsum("kij,kj,klj->kil", vecs, inv, vecs)


def _ridge_solve(a: FloatArray, b: FloatArray, ridge: float) -> tuple[FloatArray, float]:
    lam = ridge * np.trace(a) / a.shape[0]
    regularised = a + lam * np.eye(a.shape[0])
    cond = float(np.linalg.cond(regularised))
    try:
        x = np.linalg.solve(regularised, b)
    except np.linalg.LinAlgError:
        raise LstdError(f"singular system (condition number {cond:.3g})") from None
    if not np.all(np.isfinite(x)):
        raise LstdError(f"non-finite solution (condition number {cond:.3g})")
    return x, cond


def compatible_dpg(
    episodes: Sequence[Episode],
    feature_map: FeatureMap,
    *,
    form: DpgForm | str = DpgForm.WHITENED,
    critic_target: CriticTarget | str = CriticTarget.LSTD,
    gamma: float = 1.0,
    ridge: float = 1e-9,
    critic_ridge: float = 1e-6,
    covariances: Sequence[ArrayLike] | None = None,
    scale: ArrayLike | None = None,
) -> CompatibleDpgResult:
    """w, the gradient and the natural gradient from a batch (module docstring).

    ``covariances``: one (K_i, n_a, n_a) array of Sigma_k per episode of ``episodes`` (same
    order, K_i its usable transitions); required by the whitened form. ``critic_ridge`` is the
    LSTD critic's (absolute, mean form, as :func:`asv_learner.lstd.lstd_critic`).
    """
    form, critic_target = DpgForm(form), CriticTarget(critic_target)
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma: must be in (0, 1], got {gamma}")
    if not ridge >= 0.0:
        raise ValueError(f"ridge: must be >= 0, got {ridge}")
    if form is DpgForm.WHITENED:
        if covariances is None:
            raise ValueError("covariances: the whitened form needs Sigma_k of every transition")
        if len(covariances) != len(episodes):
            raise ValueError(f"covariances: {len(covariances)} for {len(episodes)} episodes")
    used = [i for i, e in enumerate(episodes) if e.transitions]
    if not used:
        raise LstdError("no transitions in the given episodes")
    data: list[EpisodeArrays] = [episodes[i].arrays for i in used]
    n_theta = data[0].policy_sensitivities.shape[1]
    z = np.ones(n_theta) if scale is None else np.asarray(scale, dtype=float).reshape(-1)
    if z.shape != (n_theta,) or not np.all(z > 0):
        raise ValueError(f"scale: expected {n_theta} entries > 0")

    # the target delta_k and the baseline
    if critic_target is CriticTarget.LSTD:
        critic = lstd_critic(
            [episodes[i] for i in used], feature_map, gamma=gamma, ridge=critic_ridge
        )
        v, critic_cond = critic.solution, critic.condition_number
        deltas = []
        for d in data:
            nxt = np.where(d.terminal[:, None], 0.0, feature_map(d.next_states)) @ v
            deltas.append(d.stage_costs + gamma * nxt - feature_map(d.states) @ v)
    else:
        ret = [returns_to_go(episodes[i], gamma) for i in used]
        phi = np.concatenate([feature_map(d.states) for d in data])
        g_all = np.concatenate(ret)
        n = g_all.size
        a = phi.T @ phi / n
        regularised = a + critic_ridge * np.eye(a.shape[0])
        critic_cond = float(np.linalg.cond(regularised))
        v = np.linalg.solve(regularised, phi.T @ g_all / n)
        deltas = [r - feature_map(d.states) @ v for r, d in zip(ret, data, strict=True)]
    delta = np.concatenate(deltas)

    sens = np.concatenate([d.policy_sensitivities for d in data]) * z[None, :, None]
    noise = np.concatenate([d.actions - d.policy_actions for d in data])
    if form is DpgForm.WHITENED:
        assert covariances is not None
        cov = np.concatenate([np.asarray(covariances[i], dtype=float) for i in used])
        if cov.shape != (noise.shape[0], noise.shape[1], noise.shape[1]):
            raise ValueError(f"covariances: shape {cov.shape}, expected (K, n_a, n_a) per episode")
        prec = _precisions(cov)
        weighted = np.einsum("kij,kjl->kil", sens, prec)  # G_k P_k
    else:
        weighted = sens
    psi = np.einsum("kij,kj->ki", weighted, noise)
    n = delta.size
    w, adv_cond = _ridge_solve(psi.T @ psi / n, psi.T @ delta / n, ridge)
    metric = np.einsum("kij,klj->il", weighted, sens) / len(data)  # (1/m) sum_k G P G^T
    gradient = metric @ w
    for arr in (gradient, w, metric, v):
        arr.setflags(write=False)
    return CompatibleDpgResult(
        gradient=gradient,
        natural_gradient=w,
        metric=metric,
        v=v,
        advantage_condition=adv_cond,
        critic_condition=critic_cond,
        n_episodes=len(data),
        n_transitions=n,
        form=form,
        critic_target=critic_target,
    )
