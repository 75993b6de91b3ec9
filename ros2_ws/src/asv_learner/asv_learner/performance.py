"""Closed-loop performance J (paper eq. ``J``) of episodes and of a batch.

J = sum_{k=0}^{K-1} gamma^k L(s_k, a_k), with ``Episode.stage_costs[k]`` = L(s_k, a_k) -- the
stage costs of every step, including steps whose transition was excluded from learning.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from asv_learner.transitions import Episode


def discounted_return(stage_costs: ArrayLike, gamma: float = 1.0) -> float:
    """sum_k gamma^k L_k (eq. J) for one episode's stage costs L_0..L_{K-1}."""
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma: must be in (0, 1], got {gamma}")
    costs = np.asarray(stage_costs, dtype=np.float64).reshape(-1)
    return float(np.sum(costs * gamma ** np.arange(costs.shape[0])))


def episode_performance(episode: Episode, gamma: float = 1.0) -> float:
    """J of one episode (NaN if a stage cost is missing: see ``Episode.complete``)."""
    return discounted_return(episode.stage_costs, gamma)


@dataclass(frozen=True)
class PerformanceSummary:
    """J over a batch of episodes. ``values`` holds J of the episodes counted (finished and
    complete); cut-off or incomplete episodes are counted in ``n_unfinished``/``n_incomplete``
    and left out of the statistics, since their J is not comparable."""

    values: tuple[float, ...]
    mean: float  # NaN when no episode counts
    std: float  # sample std (ddof = 1); 0.0 for a single episode, NaN for none
    n_success: int
    n_unfinished: int
    n_incomplete: int
    mean_length: float

    @property
    def n(self) -> int:
        return len(self.values)

    def to_dict(self) -> dict[str, Any]:
        return {
            "values": list(self.values),
            "mean": self.mean,
            "std": self.std,
            "n": self.n,
            "n_success": self.n_success,
            "n_unfinished": self.n_unfinished,
            "n_incomplete": self.n_incomplete,
            "mean_length": self.mean_length,
        }


def performance_summary(episodes: Sequence[Episode], gamma: float = 1.0) -> PerformanceSummary:
    """Mean and std of J over the finished, complete episodes of a batch."""
    counted = [e for e in episodes if e.finished and e.complete]
    values = tuple(episode_performance(e, gamma) for e in counted)
    if values:
        mean = float(np.mean(values))
        std = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
        mean_length = float(np.mean([e.length for e in counted]))
    else:
        mean = std = mean_length = float("nan")
    return PerformanceSummary(
        values=values,
        mean=mean,
        std=std,
        n_success=sum(1 for e in counted if e.success),
        n_unfinished=sum(1 for e in episodes if not e.finished),
        n_incomplete=sum(1 for e in episodes if e.finished and not e.complete),
        mean_length=mean_length,
    )
