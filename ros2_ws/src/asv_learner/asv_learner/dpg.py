"""The paper's compatible deterministic policy gradient (eq. ``new_theta``, Algorithm 1):

    grad_theta J ~= E_m { sum_k grad_theta pi(s_k) grad_theta pi(s_k)^T w }      (eq. new_theta)

with w the LSTD compatible weights (:func:`asv_learner.lstd.lstd_advantage`), and the critic's
feature map from the configured state normalisation. ``estimators.LstdDpgEstimator`` composes
them; the other forms and targets of issue 24 are :mod:`asv_learner.compatible_dpg`'s. The step
theta <- theta - alpha grad_theta J (eq. ``update theta``) is ``experiment.StepRule``'s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asv_learner.config import LearnerConfig
from asv_learner.features import StateFeatures, StateNormalizer
from asv_learner.transitions import Episode

FloatArray = NDArray[np.float64]


class DpgError(ValueError):
    """The gradient cannot be computed from the given episodes and w."""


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


def feature_map_from_config(config: LearnerConfig) -> StateFeatures:
    """Phi of V_v with the configured fixed state normalisation."""
    return StateFeatures(
        StateNormalizer(config.state_offset, config.state_scale, config.angle_states)
    )
