"""LSTD estimates of the critic V_v and the compatible advantage weights w (paper eq.
``lstdq_1`` and ``lstdq_2``).

Both solve a linear system built from sums over the transitions of m episodes:

- critic (eq. lstdq_1):    [sum Phi(s_k)(Phi(s_k) - gamma Phi(s_{k+1}))^T] v = sum Phi(s_k) L_k,
  with Phi(s_{k+1}) = 0 on a terminal transition;
- advantage (eq. lstdq_2): [sum Psi_k Psi_k^T] w = sum (L_k + gamma V_v(s_{k+1}) - V_v(s_k)) Psi_k,
  Psi_k = grad_theta pi_theta(s_k) (a_k - pi_theta(s_k)) (eq. Q_w), V_v(s_{k+1}) = 0 if terminal.

Averaging over the m episodes (E_m) is a named option, :class:`Averaging`:

- ``PER_EPISODE`` -- the paper's literal E_m: one system per episode, the m solutions averaged;
- ``POOLED`` (default) -- the sums run over all transitions of the m episodes, one solve.

The default is POOLED because it is the LSTD estimator itself (Lagoudakis & Parr 2003) over
all m*K samples, consistent as the sample grows. Averaging per-episode solutions averages
ratio estimators A_i^-1 b_i, whose bias does not shrink with m, and each per-episode system
sees a single trajectory -- a curve in state space on which the 28 quadratic features are
nearly collinear -- so its matrix is ill-conditioned and the ridge term, not the data, fixes
part of the solution. In the tests' linear-quadratic benchmark the per-episode average is
visibly biased where the pooled estimate matches the Lyapunov truth.

Every system is solved in mean form, (A/N + ridge I) x = b/N with N its number of transitions,
so the ridge keeps one meaning whatever K and m are; the 2-norm condition number of the
regularised matrix is reported.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from asv_learner.transitions import Episode, EpisodeArrays

FloatArray = NDArray[np.float64]
FeatureMap = Callable[[FloatArray], FloatArray]


class LstdError(ValueError):
    """An LSTD system cannot be formed or solved (no data, singular, non-finite)."""


class Averaging(str, Enum):
    """How E_m over the m episodes is taken (see the module docstring)."""

    POOLED = "pooled"
    PER_EPISODE = "per_episode"


@dataclass(frozen=True, eq=False)
class LstdSolution:
    """Solution of one LSTD estimate (v for the critic, w for the advantage)."""

    solution: FloatArray
    condition_number: float  # of the solved system; PER_EPISODE: the worst of them
    condition_numbers: tuple[float, ...]  # one per solved system
    averaging: Averaging
    n_episodes: int  # episodes that contributed (with at least one transition)
    n_transitions: int


def _solve(
    matrix: FloatArray, rhs: FloatArray, ridge: float, what: str
) -> tuple[FloatArray, float]:
    regularised = matrix + ridge * np.eye(matrix.shape[0])
    condition = float(np.linalg.cond(regularised))
    try:
        x = np.linalg.solve(regularised, rhs)
    except np.linalg.LinAlgError:
        raise LstdError(f"{what}: singular system (condition number {condition:.3g})") from None
    if not np.all(np.isfinite(x)):
        raise LstdError(f"{what}: non-finite solution (condition number {condition:.3g})")
    return x, condition


def _data(episodes: Sequence[Episode]) -> list[EpisodeArrays]:
    data = [e.arrays for e in episodes if e.transitions]
    if not data:
        raise LstdError("no transitions in the given episodes")
    first = data[0]
    for d in data[1:]:
        if (
            d.states.shape[1:] != first.states.shape[1:]
            or d.policy_sensitivities.shape[1:] != first.policy_sensitivities.shape[1:]
        ):
            raise LstdError(
                f"episodes differ in shape: states {d.states.shape[1:]} vs "
                f"{first.states.shape[1:]}, policy_sensitivity {d.policy_sensitivities.shape[1:]}"
                f" vs {first.policy_sensitivities.shape[1:]}"
            )
    return data


def _check(gamma: float, ridge: float) -> None:
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma: must be in (0, 1], got {gamma}")
    if not ridge >= 0.0:
        raise ValueError(f"ridge: must be >= 0, got {ridge}")


def _stack(data: list[EpisodeArrays]) -> EpisodeArrays:
    """All transitions of several episodes as one array set (the pooled sums are its sums)."""
    if len(data) == 1:
        return data[0]
    return EpisodeArrays(
        states=np.concatenate([d.states for d in data]),
        next_states=np.concatenate([d.next_states for d in data]),
        stage_costs=np.concatenate([d.stage_costs for d in data]),
        terminal=np.concatenate([d.terminal for d in data]),
        policy_actions=np.concatenate([d.policy_actions for d in data]),
        actions=np.concatenate([d.actions for d in data]),
        policy_sensitivities=np.concatenate([d.policy_sensitivities for d in data]),
    )


def _estimate(
    data: list[EpisodeArrays],
    system: Callable[[EpisodeArrays], tuple[FloatArray, FloatArray]],
    ridge: float,
    averaging: Averaging,
    what: str,
) -> LstdSolution:
    """Solve ``system`` (matrix sum, rhs sum) pooled over all episodes or per episode."""
    averaging = Averaging(averaging)
    n_total = sum(d.stage_costs.shape[0] for d in data)
    if averaging is Averaging.POOLED:
        matrix, rhs = system(_stack(data))
        x, cond = _solve(matrix / n_total, rhs / n_total, ridge, what)
        conds = (cond,)
    else:
        solutions = []
        conds_list = []
        for i, d in enumerate(data):
            n = d.stage_costs.shape[0]
            matrix, rhs = system(d)
            x_i, cond_i = _solve(matrix / n, rhs / n, ridge, f"{what} (episode {i})")
            solutions.append(x_i)
            conds_list.append(cond_i)
        x = np.mean(solutions, axis=0)  # E_m of the per-episode solutions
        conds = tuple(conds_list)
    x.setflags(write=False)
    return LstdSolution(
        solution=x,
        condition_number=max(conds),
        condition_numbers=conds,
        averaging=averaging,
        n_episodes=len(data),
        n_transitions=n_total,
    )


def _next_features(data: EpisodeArrays, feature_map: FeatureMap) -> FloatArray:
    phi_next = feature_map(data.next_states)
    return np.where(data.terminal[:, None], 0.0, phi_next)  # Phi(s_{K+1}) = 0 at the end


def lstd_critic(
    episodes: Sequence[Episode],
    feature_map: FeatureMap,
    *,
    gamma: float,
    ridge: float,
    averaging: Averaging = Averaging.POOLED,
) -> LstdSolution:
    """v of the baseline V_v(s) = Phi(s)^T v by LSTD (eq. lstdq_1).

    ``feature_map`` maps a batch of states (K, n_s) to features (K, n_phi).
    """
    _check(gamma, ridge)

    def system(data: EpisodeArrays) -> tuple[FloatArray, FloatArray]:
        phi = feature_map(data.states)
        phi_next = _next_features(data, feature_map)
        matrix = phi.T @ (phi - gamma * phi_next)  # eq. lstdq_1, left factor
        rhs = phi.T @ data.stage_costs  # eq. lstdq_1, sum Phi(s_k) L(s_k, a_k)
        return matrix, rhs

    return _estimate(_data(episodes), system, ridge, averaging, "lstd_critic")


def compatible_features(data: EpisodeArrays) -> FloatArray:
    """Psi(s_k, a_k) = grad_theta pi_theta(s_k) (a_k - pi_theta(s_k)), shape (K, n_theta)
    (eq. Q_w)."""
    return np.einsum("kij,kj->ki", data.policy_sensitivities, data.actions - data.policy_actions)


def lstd_advantage(
    episodes: Sequence[Episode],
    critic: LstdSolution,
    feature_map: FeatureMap,
    *,
    gamma: float,
    ridge: float,
    averaging: Averaging = Averaging.POOLED,
) -> LstdSolution:
    """w of the compatible approximation Q_w = Psi^T w + V_v (eq. lstdq_2), given the critic v.

    Needs exploration: with a_k = pi_theta(s_k) every Psi_k is 0 and w is fixed by the ridge
    alone (the condition number then reports it).
    """
    _check(gamma, ridge)
    v = critic.solution

    def system(data: EpisodeArrays) -> tuple[FloatArray, FloatArray]:
        psi = compatible_features(data)
        value = feature_map(data.states) @ v
        value_next = _next_features(data, feature_map) @ v
        td = data.stage_costs + gamma * value_next - value  # L + gamma V_v(s') - V_v(s)
        matrix = psi.T @ psi  # eq. lstdq_2, sum Psi Psi^T
        rhs = psi.T @ td  # eq. lstdq_2, sum (L + gamma V(s') - V(s)) Psi
        return matrix, rhs

    return _estimate(_data(episodes), system, ridge, averaging, "lstd_advantage")
