"""Disturbance tau_a statistics and frames; the Gymnasium-style environment API."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from asv_sim.disturbance import Disturbance
from asv_sim.env import AsvEnv
from asv_sim.scenario import DisturbanceConfig


def test_disturbance__mean_and_variance():
    dist = Disturbance(DisturbanceConfig(variance=4e-3, bias=(1.0, -2.0, 0.5)), seed=3)
    draws = np.array([dist.sample(psi=1.0) for _ in range(20000)])
    std_err = math.sqrt(4e-3 / 20000)
    np.testing.assert_allclose(draws.mean(axis=0), [1.0, -2.0, 0.5], atol=5 * std_err)
    np.testing.assert_allclose(draws.var(axis=0), 4e-3, rtol=0.05)
    assert abs(np.corrcoef(draws.T)[0, 1]) < 0.05  # independent components (variance * I)


def test_disturbance__ned_bias_rotated_into_body_frame():
    ned = Disturbance(DisturbanceConfig(variance=0.0, bias=(-3.0, 4.0, 1.0), bias_frame="ned"))
    # heading east (psi = pi/2): north force -3 pushes to port (-y_b), east force 4 is surge
    np.testing.assert_allclose(ned.sample(psi=math.pi / 2), [4.0, 3.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(ned.sample(psi=0.0), [-3.0, 4.0, 1.0], atol=1e-12)
    body = Disturbance(DisturbanceConfig(variance=0.0, bias=(-3.0, 4.0, 1.0)))
    np.testing.assert_allclose(body.sample(psi=math.pi / 2), [-3.0, 4.0, 1.0], atol=0)


def test_disturbance__seed_restarts_stream():
    dist = Disturbance(DisturbanceConfig(), seed=5)
    first = [dist.sample(0.0) for _ in range(3)]
    dist.reset(5)
    assert np.array_equal(first, [dist.sample(0.0) for _ in range(3)])
    dist.reset(6)
    assert not np.array_equal(first[0], dist.sample(0.0))


def test_env__reset_step_api(vessel, scenario_config):
    env = AsvEnv(vessel, dataclasses.replace(scenario_config, step_cap=4))
    obs, info = env.reset(seed=2)
    assert obs.shape == (6,) and info["step"] == 0 and info["seed"] == 2
    np.testing.assert_allclose(obs, [0.0, 0.0, math.pi / 4, 0.4, 0.0, 0.0])
    low, high = env.action_bounds
    np.testing.assert_allclose(
        low,
        [
            -100,
            0,
            0,
            math.pi / 2,
            -math.pi / 2 - 17 * math.pi / 18,
            math.pi / 2 - 17 * math.pi / 18,
        ],
    )
    np.testing.assert_allclose(high[:3], [100, 200, 200])
    assert env.observation["names"] == ("x", "y", "psi", "u", "v", "r")
    outcomes = []
    for _ in range(4):
        obs, reward, terminated, truncated, info = env.step([0.0, 50.0, 50.0, math.pi / 2, 0, 0])
        assert reward == -info["stage_cost"] and obs.shape == (6,)
        outcomes.append((terminated, truncated))
    assert outcomes[-1] == (False, True) and info["failed"]
    assert reward == pytest.approx(-(info["breakdown"].total))
    with pytest.raises(RuntimeError):
        env.step([0.0, 50.0, 50.0, math.pi / 2, 0, 0])


def test_env__reduced_action_and_determinism(vessel, scenario_config):
    env5 = AsvEnv(vessel, scenario_config, reduced_action=True)
    env6 = AsvEnv(vessel, scenario_config)
    assert env5.action_space.shape == (5,)
    env5.reset(seed=9)
    env6.reset(seed=9, options={"eta0": [0.0, 0.0, math.pi / 4]})
    for k in range(10):
        f = [5.0 * k, 60.0, 40.0]
        a5 = env5.step([*f, 0.3, -0.2])
        a6 = env6.step([*f, math.pi / 2, 0.3, -0.2])
        assert a5[0].tobytes() == a6[0].tobytes() and a5[1] == a6[1]
    with pytest.raises(ValueError, match="5 numbers"):
        env5.step([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(0)
    assert env5.action_space.contains(env5.action_space.sample(rng))
