"""The sea state (scenario_sea_state.yaml): Gauss-Markov statistics, per-seed current and start
pose (reproducible, inside their sector and box), and the default scenario's stream unchanged."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from asv_model.scenario import PACKAGE_DIR, DisturbanceConfig, Scenario, load_scenario_config
from asv_sim.disturbance import Disturbance, gauss_markov_coefficient
from asv_sim.simulator import Simulator

SEA_STATE = PACKAGE_DIR / "config" / "scenario_sea_state.yaml"


@pytest.fixture(scope="module")
def sea_state():
    return load_scenario_config(SEA_STATE)


def test_gauss_markov__mean_std_and_lag_tau_autocorrelation():
    dt, tau, sigma = 0.5, 10.0, 2.0
    cfg = DisturbanceConfig(
        variance=0.0, gauss_markov_std=(sigma, sigma, 0.0), gauss_markov_time=tau
    )
    dist = Disturbance(cfg, seed=11, dt=dt)
    n = 200_000  # 10^4 correlation times
    x = np.array([dist.sample(psi=0.0)[0] for _ in range(n)])  # psi 0: NED x is surge
    lag = round(tau / dt)
    # the mean of a correlated sample has std sigma sqrt(2 tau / (n dt)) ~ 0.028 here
    assert abs(x.mean()) < 4 * sigma * math.sqrt(2 * tau / (n * dt))
    assert x.std() == pytest.approx(sigma, rel=0.05)
    rho = float(np.corrcoef(x[:-lag], x[lag:])[0, 1])
    assert rho == pytest.approx(math.exp(-1.0), abs=0.03)
    # one step: a = exp(-dt / tau)
    assert float(np.corrcoef(x[:-1], x[1:])[0, 1]) == pytest.approx(
        gauss_markov_coefficient(dt, tau), abs=0.01
    )


def test_gauss_markov__needs_dt_and_valid_config():
    with pytest.raises(ValueError, match="dt"):
        Disturbance(DisturbanceConfig(gauss_markov_std=(1.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="gauss_markov_time"):
        DisturbanceConfig(gauss_markov_time=0.0)
    with pytest.raises(ValueError, match="current_sector"):
        DisturbanceConfig(current_sector=4.0)
    with pytest.raises(ValueError, match="start_pose_spread"):
        dataclasses.replace(load_scenario_config(), start_pose_spread=(-1.0, 0.0, 0.0))


def test_sea_state__current_and_start_reproducible_and_inside_sector_and_box(vessel, sea_state):
    d = sea_state.disturbance
    assert d.current_force > 0 and d.current_sector > 0 and max(d.gauss_markov_std) > 0
    scenario = Scenario(sea_state, vessel.radius)
    dist = Disturbance(d, 0, sea_state.dt)
    start = np.array(sea_state.start_pose)
    spread = np.array(sea_state.start_pose_spread)
    directions, poses = [], []
    for seed in range(200):
        dist.reset(seed)
        directions.append(dist.current_direction)
        np.testing.assert_allclose(
            np.linalg.norm(dist.current_ned[:2]), d.current_force, rtol=1e-12
        )
        poses.append(scenario.start_pose_for_seed(seed))
    directions = np.array(directions)
    poses = np.array(poses)
    assert np.all(np.abs(directions - d.current_direction) <= d.current_sector)
    assert np.all(np.abs(poses - start) <= spread)
    # spread over the sector and box, not a constant
    assert np.ptp(directions) > d.current_sector and np.all(np.ptp(poses, axis=0) > spread)
    # the same seed gives the same draws whatever ran before
    dist.reset(7)
    first = dist.current_direction, [dist.sample(0.3) for _ in range(5)]
    dist.reset(8)
    dist.sample(0.0)
    dist.reset(7)
    assert first[0] == dist.current_direction
    assert np.array_equal(first[1], [dist.sample(0.3) for _ in range(5)])
    np.testing.assert_array_equal(scenario.start_pose_for_seed(7), scenario.start_pose_for_seed(7))


def test_sea_state__simulator_applies_it_from_the_episode_seed(vessel, sea_state):
    sim = Simulator(vessel, sea_state)
    s0 = sim.reset(seed=42)
    expected = Scenario(sea_state, vessel.radius).start_pose_for_seed(42)
    expected[2] = math.atan2(math.sin(expected[2]), math.cos(expected[2]))
    np.testing.assert_allclose(s0.eta, expected, atol=1e-12)
    tau_a = [sim.step(np.zeros(3), sim.initial_alpha).info["tau_a"] for _ in range(3)]
    ref = Disturbance(sea_state.disturbance, 0, sea_state.dt)
    ref.reset(42)
    # the first tau_a at psi_0; the current alone is a few newtons, far above the white noise
    np.testing.assert_allclose(tau_a[0], ref.sample(float(s0.s[2])), atol=1e-12)
    assert 1.0 < np.linalg.norm(tau_a[0][:2]) < 20.0
    # an explicit eta0 (ResetEpisode with a given initial state) is used as given
    np.testing.assert_allclose(sim.reset(seed=42, eta0=[1.0, 2.0, 0.5]).eta, [1.0, 2.0, 0.5])


def test_default_scenario__disturbance_stream_and_start_unchanged(vessel, scenario_config):
    """The paper's tau_a: exactly sqrt(1e-3) times the seed's standard normals, in order, and
    the fixed start A; nothing of the sea state draws."""
    d = scenario_config.disturbance
    assert d.current_force == 0 and not any(d.gauss_markov_std)
    assert scenario_config.start_pose_spread == (0.0, 0.0, 0.0)
    sim = Simulator(vessel, scenario_config)
    s0 = sim.reset(seed=123)
    np.testing.assert_array_equal(s0.eta, [0.0, 0.0, math.pi / 4])
    got = [sim.step(np.zeros(3), sim.initial_alpha).info["tau_a"] for _ in range(50)]
    rng = np.random.default_rng(123)
    want = [np.zeros(3) + math.sqrt(1e-3) * rng.standard_normal(3) for _ in range(50)]
    assert np.array_equal(np.array(got), np.array(want))  # bit-identical
