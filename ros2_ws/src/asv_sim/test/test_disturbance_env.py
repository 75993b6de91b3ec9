"""Disturbance tau_a statistics and frames (the Gymnasium environment: test_gym_env.py)."""

from __future__ import annotations

import math

import numpy as np

from asv_model.scenario import DisturbanceConfig
from asv_sim.disturbance import Disturbance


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
