"""Compatible deterministic policy gradient and the projected parameter update (paper eq.
``new_theta``, ``update theta``; Algorithm 1).

    grad_theta J ~= E_m { sum_k grad_theta pi(s_k) grad_theta pi(s_k)^T w }      (eq. new_theta)
    theta <- Proj_[lower, upper]( theta + limit(-alpha grad_theta J) )

``limit`` applies, in this order, an optional per-element relative cap
|d_i| <= rho * max(|theta_i|, floor) (clipping each element) and an optional trust region
||d||_2 <= r (scaling the whole step, direction kept). The projection onto the box then only
shortens elements, so both caps still hold for the step actually taken.

``LearnerConfig.dpg_form`` / ``critic_target`` other than the paper's (paper, lstd) compute w
and the gradient with :func:`asv_learner.compatible_dpg.compatible_dpg` (the whitened form
needs each episode's Sigma_k); ``dpg_step``: ``paper`` steps along the gradient (the optional
caps as configured, none by default: the paper's literal step), ``trust_region`` the same with
the radius required, ``natural`` along w (the natural gradient).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asv_learner.compatible_dpg import CriticTarget, DpgForm, compatible_dpg
from asv_learner.config import LearnerConfig
from asv_learner.features import StateFeatures, StateNormalizer
from asv_learner.lstd import FeatureMap, LstdSolution, lstd_advantage, lstd_critic
from asv_learner.transitions import Episode

FloatArray = NDArray[np.float64]


class DpgError(ValueError):
    """The gradient or the update cannot be computed safely; theta must stay unchanged."""


def compatible_dpg_gradient(episodes: Sequence[Episode], w: ArrayLike) -> FloatArray:
    """E_m { sum_k grad_theta pi(s_k) grad_theta pi(s_k)^T w } (eq. new_theta).

    The mean is over the episodes that have at least one usable transition.
    """
    w_arr = np.asarray(w, dtype=np.float64)
    used = [e.arrays for e in episodes if e.transitions]
    if not used:
        raise DpgError("no transitions in the given episodes")
    sens = np.concatenate([d.policy_sensitivities for d in used])  # (sum K, n_theta, n_a)
    if sens.shape[1] != w_arr.shape[0]:
        raise DpgError(f"w has {w_arr.shape[0]} entries, policy_sensitivity {sens.shape[1]} rows")
    grad_a_q = np.einsum("kij,i->kj", sens, w_arr)  # grad_a Q_w = grad_theta pi^T w
    total = np.einsum("kij,kj->i", sens, grad_a_q)  # sum over all k of all m episodes
    return total / len(used)


def _vector(value: ArrayLike, name: str, n: int | None = None) -> FloatArray:
    arr = np.array(value, dtype=np.float64).reshape(-1)
    if n is not None and arr.shape[0] != n:
        raise DpgError(f"{name}: expected {n} entries, got {arr.shape[0]}")
    return arr


def project_onto_box(theta: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> FloatArray:
    """Euclidean projection of theta onto {lower <= theta <= upper} (+-inf allowed)."""
    t = _vector(theta, "theta")
    lo = _vector(lower, "lower", t.shape[0])
    hi = _vector(upper, "upper", t.shape[0])
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise DpgError("bounds: need lower <= upper, no NaN")
    return np.minimum(np.maximum(t, lo), hi)


@dataclass(frozen=True, eq=False)
class StepResult:
    """One projected, limited gradient step."""

    theta_before: FloatArray
    theta_after: FloatArray
    step: FloatArray  # theta_after - theta_before: the step actually taken
    proposed_step: FloatArray  # -alpha * gradient
    trust_region_active: bool  # the trust region shortened the step
    relative_limited: tuple[int, ...]  # elements clipped by the max relative change
    projected: tuple[int, ...]  # elements stopped by a bound

    @property
    def step_norm(self) -> float:
        return float(np.linalg.norm(self.step))


def limit_step(
    step: ArrayLike,
    theta: ArrayLike,
    *,
    trust_region: float | None = None,
    max_relative_change: float | None = None,
    relative_change_floor: float = 1.0,
) -> tuple[FloatArray, bool, tuple[int, ...]]:
    """Apply the relative cap then the trust region; returns (step, trust region active,
    indices clipped by the relative cap)."""
    d = _vector(step, "step").copy()
    t = _vector(theta, "theta", d.shape[0])
    clipped: tuple[int, ...] = ()
    if max_relative_change is not None:
        if max_relative_change < 0 or relative_change_floor <= 0:
            raise DpgError("max_relative_change must be >= 0 and relative_change_floor > 0")
        cap = max_relative_change * np.maximum(np.abs(t), relative_change_floor)
        over = np.abs(d) > cap
        clipped = tuple(int(i) for i in np.flatnonzero(over))
        d = np.clip(d, -cap, cap)
    active = False
    if trust_region is not None:
        if trust_region < 0:
            raise DpgError("trust_region must be >= 0")
        norm = float(np.linalg.norm(d))
        if norm > trust_region:
            d = d * (trust_region / norm)
            active = True
    return d, active, clipped


def dpg_step(
    theta: ArrayLike,
    gradient: ArrayLike,
    *,
    learning_rate: float,
    lower: ArrayLike,
    upper: ArrayLike,
    trust_region: float | None = None,
    max_relative_change: float | None = None,
    relative_change_floor: float = 1.0,
) -> StepResult:
    """theta <- Proj(theta + limit(-learning_rate * gradient)) (eq. update theta).

    theta must already lie within the bounds (a theta outside them is a configuration
    mismatch to be fixed, not silently moved); a non-finite gradient is refused.
    """
    t = _vector(theta, "theta")
    g = _vector(gradient, "gradient", t.shape[0])
    lo = _vector(lower, "lower", t.shape[0])
    hi = _vector(upper, "upper", t.shape[0])
    if not np.all(np.isfinite(t)):
        raise DpgError("theta: contains NaN or inf")
    if not np.all(np.isfinite(g)):
        raise DpgError("gradient: contains NaN or inf; no update")
    if not (np.isfinite(learning_rate) and learning_rate > 0):
        raise DpgError(f"learning_rate: must be finite and > 0, got {learning_rate}")
    outside = np.flatnonzero((t < lo) | (t > hi))
    if outside.size:
        raise DpgError(f"theta: entries {outside.tolist()} lie outside the bounds")
    proposed = -learning_rate * g
    limited, active, clipped = limit_step(
        proposed,
        t,
        trust_region=trust_region,
        max_relative_change=max_relative_change,
        relative_change_floor=relative_change_floor,
    )
    raw = t + limited
    after = project_onto_box(raw, lo, hi)
    projected = tuple(int(i) for i in np.flatnonzero(after != raw))
    for arr in (t, after, proposed):
        arr.setflags(write=False)
    step = after - t
    step.setflags(write=False)
    return StepResult(
        theta_before=t,
        theta_after=after,
        step=step,
        proposed_step=proposed,
        trust_region_active=active,
        relative_limited=clipped,
        projected=projected,
    )


@dataclass(frozen=True, eq=False)
class DpgResult:
    """Everything one learning update computed (Algorithm 1, one pass of the outer loop)."""

    gradient: FloatArray
    gradient_norm: float
    step: StepResult
    critic: LstdSolution  # v (eq. lstdq_1)
    advantage: LstdSolution  # w (eq. lstdq_2)
    learning_rate: float
    n_episodes: int
    n_transitions: int
    n_excluded: int  # transition slots of the batch that were not used
    theta_versions: tuple[int, ...]

    @property
    def theta_before(self) -> FloatArray:
        return self.step.theta_before

    @property
    def theta_after(self) -> FloatArray:
        return self.step.theta_after

    @property
    def critic_condition(self) -> float:
        return self.critic.condition_number

    @property
    def advantage_condition(self) -> float:
        return self.advantage.condition_number

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for logs and the learning history."""
        return {
            "gradient": self.gradient.tolist(),
            "gradient_norm": self.gradient_norm,
            "theta_before": self.theta_before.tolist(),
            "theta_after": self.theta_after.tolist(),
            "step": self.step.step.tolist(),
            "step_norm": self.step.step_norm,
            "proposed_step": self.step.proposed_step.tolist(),
            "trust_region_active": self.step.trust_region_active,
            "relative_limited": list(self.step.relative_limited),
            "projected": list(self.step.projected),
            "learning_rate": self.learning_rate,
            "critic_condition": self.critic_condition,
            "advantage_condition": self.advantage_condition,
            "averaging": self.critic.averaging.value,
            "n_episodes": self.n_episodes,
            "n_transitions": self.n_transitions,
            "n_excluded": self.n_excluded,
            "theta_versions": list(self.theta_versions),
        }


def feature_map_from_config(config: LearnerConfig) -> StateFeatures:
    """Phi of V_v with the configured fixed state normalisation."""
    return StateFeatures(
        StateNormalizer(config.state_offset, config.state_scale, config.angle_states)
    )


def dpg_update(
    episodes: Sequence[Episode],
    theta: ArrayLike,
    config: LearnerConfig,
    *,
    feature_map: FeatureMap | None = None,
    learning_rate: float | None = None,
    covariances: Sequence[ArrayLike] | None = None,
) -> DpgResult:
    """One learning update from a batch of episodes: v, w, gradient and the limited, projected
    step (Algorithm 1). ``learning_rate`` overrides ``config.learning_rate`` (e.g. a schedule).
    """
    episodes = list(episodes)
    t = _vector(theta, "theta")
    versions = tuple(sorted(set().union(*(e.theta_versions for e in episodes))))
    if len(versions) > 1 and not config.allow_mixed_theta_versions:
        raise DpgError(f"episodes were collected with several theta versions {list(versions)}")
    phi = feature_map if feature_map is not None else feature_map_from_config(config)
    critic = lstd_critic(
        episodes, phi, gamma=config.gamma, ridge=config.ridge, averaging=config.averaging
    )
    advantage = lstd_advantage(
        episodes,
        critic,
        phi,
        gamma=config.gamma,
        ridge=config.ridge,
        averaging=config.averaging,
    )
    if config.dpg_form is DpgForm.PAPER and config.critic_target is CriticTarget.LSTD:
        gradient = compatible_dpg_gradient(episodes, advantage.solution)
        natural = np.array(advantage.solution)
    else:
        try:
            res = compatible_dpg(
                episodes,
                phi,
                form=config.dpg_form,
                critic_target=config.critic_target,
                gamma=config.gamma,
                ridge=max(config.ridge, 1e-9),
                critic_ridge=config.ridge,
                covariances=covariances,
            )
        except ValueError as exc:
            raise DpgError(str(exc)) from None
        gradient, natural = np.array(res.gradient), np.array(res.natural_gradient)
    if config.dpg_step == "natural":
        gradient = natural  # the step goes along w
    if gradient.shape != t.shape:
        raise DpgError(f"theta has {t.shape[0]} entries, the sensitivities {gradient.shape[0]}")
    alpha = config.learning_rate if learning_rate is None else learning_rate
    step = dpg_step(
        t,
        gradient,
        learning_rate=alpha,
        lower=config.theta_lower,
        upper=config.theta_upper,
        trust_region=config.trust_region,
        max_relative_change=config.max_relative_change,
        relative_change_floor=config.relative_change_floor,
    )
    gradient.setflags(write=False)
    return DpgResult(
        gradient=gradient,
        gradient_norm=float(np.linalg.norm(gradient)),
        step=step,
        critic=critic,
        advantage=advantage,
        learning_rate=float(alpha),
        n_episodes=critic.n_episodes,
        n_transitions=critic.n_transitions,
        n_excluded=sum(e.n_excluded for e in episodes),
        theta_versions=versions,
    )
