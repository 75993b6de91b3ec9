"""ROS-free closed-loop episodes: an EpisodeSpec names its outcome whatever ran before."""

from __future__ import annotations

import numpy as np
import pytest

from asv_learner.performance import episode_performance
from asv_learner.rollout import ClosedLoopRunner, EpisodeSpec, RolloutSetup
from asv_mpc_controller.exploration import ExplorationConfig
from asv_mpc_controller.theta import THETA_0

SETUP = RolloutSetup(scenario_overrides=(("step_cap", 12),))
EXPLORE = ExplorationConfig(enabled=True, correlation_time=5.0)


@pytest.fixture(scope="module")
def runner() -> ClosedLoopRunner:
    return ClosedLoopRunner(SETUP)


@pytest.mark.slow
def test_rollout__same_spec_same_outcome_in_any_order_and_process(runner) -> None:
    a = EpisodeSpec(tuple(THETA_0), seed=3, exploration=EXPLORE, exploration_seed=9)
    other = THETA_0.copy()
    other[-1] = 0.8
    b = EpisodeSpec(tuple(other), seed=4)
    first = runner.run(a)
    runner.run(b)
    again = runner.run(a)
    fresh = ClosedLoopRunner(SETUP).run(a)
    for o in (again, fresh):
        assert o.cost == first.cost and o.steps == first.steps
        assert o.min_clearance == first.min_clearance
    assert first.truncated and first.steps == 12 and not first.docked and not first.safe
    # the step-cap cost makes the cut-off episode dear, as every truncated one
    assert first.cost > 1e4


def test_rollout__transitions_carry_the_episode_and_its_cost(runner) -> None:
    spec = EpisodeSpec(
        tuple(THETA_0), seed=5, exploration=EXPLORE, exploration_seed=1, transitions=True
    )
    out = runner.run(spec)
    ep = out.episode
    assert ep is not None and ep.finished and ep.length == out.steps
    assert len(ep.transitions) == out.steps  # every solve succeeded
    assert episode_performance(ep, 1.0) == pytest.approx(out.cost, rel=1e-12)
    assert sum(out.cost_terms.values()) == pytest.approx(out.cost, rel=1e-12)
    t = ep.transitions[0]
    assert t.policy_sensitivity.shape == (THETA_0.size, t.policy_action.size)
    assert not np.allclose(t.action, t.policy_action)  # exploration applied
    assert runner.run(EpisodeSpec(tuple(THETA_0), seed=5)).episode is None
