"""One exploration config and one decay convention (issue 27): ``learning.exploration`` is the
controller's ExplorationConfig; the batch of update u explores with its stds times
``exploration_decay**(u - 1)``; the noise the controller then applies has exactly that std."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_learner.config import LearnerConfig
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_model.dynamics import cartesian_to_polar, polar_to_cartesian
from asv_model.vessel import load_vessel
from asv_mpc_controller.exploration import Exploration, ExplorationConfig
from asv_mpc_controller.theta import THETA_0

BASE = ExplorationConfig(std_fraction=0.04, angle_std=0.08)


def _node_config(decay: float) -> LearnerNodeConfig:
    learning = LearnerConfig(exploration=BASE, exploration_decay=decay)
    return LearnerNodeConfig(estimator="lstd_dpg", episodes_per_update=3, learning=learning)


@pytest.mark.parametrize("update", [1, 2, 3])
def test_batch_of_update_u__explores_with_the_stds_times_decay_to_u_minus_1(update: int) -> None:
    specs = _node_config(0.5).make_estimator().plan(THETA_0, update, base_seed=7)
    assert len(specs) == 3
    for spec in specs:
        e = spec.exploration
        assert e.enabled and e.space == BASE.space
        assert e.std_fraction == pytest.approx(0.04 * 0.5 ** (update - 1), rel=1e-12)
        assert e.angle_std == pytest.approx(0.08 * 0.5 ** (update - 1), rel=1e-12)
        assert e.correlation_time == BASE.correlation_time and e.margin == BASE.margin


def test_the_controllers_noise__has_the_std_the_episodes_config_says() -> None:
    """Update 3 with decay 0.5: thrust std 1 % of the range and angle std 0.02 rad, measured on
    the controller's own Exploration (physical space, far from every bound)."""
    spec = _node_config(0.5).make_estimator().plan(THETA_0, 3, base_seed=7)[0]
    vessel = load_vessel(None)
    exploration = Exploration(vessel, "cartesian", spec.exploration)
    exploration.start_episode(seed=spec.exploration_seed)
    force, alpha = np.array([10.0, 100.0, 100.0]), np.array([math.pi / 2, 0.3, -0.3])
    pi = polar_to_cartesian(vessel, force, alpha)
    df, da = [], []
    for _ in range(4000):
        f, al = cartesian_to_polar(vessel, exploration.apply(pi))
        df.append(f - force)
        da.append(np.asarray(al) - alpha)
    ranges = vessel.f_max - vessel.f_min
    assert np.allclose(np.std(df, axis=0), 0.01 * ranges, rtol=0.08)
    assert np.allclose(np.std(da, axis=0)[1:], 0.02, rtol=0.08)


def test_without_decay__every_batch_explores_alike() -> None:
    est = _node_config(1.0).make_estimator()
    first, later = est.plan(THETA_0, 1, 0)[0].exploration, est.plan(THETA_0, 9, 0)[0].exploration
    assert first == later
