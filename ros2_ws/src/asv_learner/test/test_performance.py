"""Closed-loop performance J (eq. J) of episodes and batches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_learner.performance import discounted_return, episode_performance, performance_summary
from asv_learner.transitions import Episode


def episode(costs: list[float], *, terminated: bool = True, truncated: bool = False) -> Episode:
    return Episode(
        episode=0, transitions=(), stage_costs=costs, terminated=terminated, truncated=truncated
    )


def test_discounted_return__matches_explicit_sum() -> None:
    costs = [1.0, 2.0, 4.0, 8.0]
    assert discounted_return(costs, 1.0) == 15.0
    assert discounted_return(costs, 0.5) == pytest.approx(1 + 1 + 1 + 1)
    assert discounted_return([], 0.9) == 0.0
    with pytest.raises(ValueError, match="gamma"):
        discounted_return(costs, 1.5)


def test_episode_performance__uses_every_stage_cost() -> None:
    assert episode_performance(episode([0.5, 1.5, 40.0])) == 42.0
    assert math.isnan(episode_performance(episode([0.5, float("nan")])))


def test_performance_summary__mean_std_and_what_is_left_out() -> None:
    eps = [
        episode([1.0, 2.0]),  # J 3, success
        episode([5.0, 0.0, 0.0, 0.0], terminated=False, truncated=True),  # J 5, failed
        episode([1.0, float("nan")]),  # incomplete: left out
        episode([2.0], terminated=False),  # cut off: left out
    ]
    summary = performance_summary(eps)
    assert summary.values == (3.0, 5.0)
    assert summary.mean == 4.0
    assert summary.std == pytest.approx(np.std([3.0, 5.0], ddof=1))
    assert (summary.n, summary.n_success, summary.n_unfinished, summary.n_incomplete) == (
        2,
        1,
        1,
        1,
    )
    assert summary.mean_length == 3.0
    assert performance_summary(eps[:1]).std == 0.0
    empty = performance_summary([])
    assert math.isnan(empty.mean) and empty.n == 0
    assert set(summary.to_dict()) >= {"mean", "std", "n", "values"}
