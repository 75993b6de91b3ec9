"""Simulator episodes: determinism, bad input, timing of L, termination and truncation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from asv_model.stage_cost import Mode
from asv_sim.sim_config import SimulatorConfig
from asv_sim.simulator import Simulator, derive_seed

CRUISE = ([0.0, 50.0, 50.0], [math.pi / 2, 0.0, 0.0])
PSI_D = 8.4 - 2 * math.pi


def _trajectory(sim: Simulator, seed: int | None, steps: int = 150) -> np.ndarray:
    sim.reset(seed=seed)
    rows = []
    for k in range(steps):
        r = sim.step([20.0 * math.sin(0.1 * k), 60.0, 40.0], [math.pi / 2, 0.1, -0.1])
        rows.append(np.concatenate([r.state.s, [r.stage_cost], r.info["tau_a"]]))
    return np.array(rows)


def test_determinism__same_seed_bit_identical_other_seed_differs(vessel, scenario_config):
    a = _trajectory(Simulator(vessel, scenario_config), seed=7)
    b = _trajectory(Simulator(vessel, scenario_config), seed=7)
    c = _trajectory(Simulator(vessel, scenario_config), seed=8)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, c)
    # derived seeds: episode n of two simulators with the same base seed agree
    s1, s2 = Simulator(vessel, scenario_config), Simulator(vessel, scenario_config)
    assert _trajectory(s1, None, 5).tobytes() == _trajectory(s2, None, 5).tobytes()
    assert s1.seed == derive_seed(0, 1) and derive_seed(0, 1) != derive_seed(0, 2)
    s3 = Simulator(vessel, scenario_config, SimulatorConfig(seed=1))
    assert _trajectory(s3, None, 5).tobytes() != _trajectory(s1, None, 5).tobytes()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command__rejected_zero_thrust_applied(vessel, scenario_config, bad):
    sim, ref = Simulator(vessel, scenario_config), Simulator(vessel, scenario_config)
    sim.reset(seed=1)
    ref.reset(seed=1)
    sim.step(*CRUISE)
    ref.step(*CRUISE)
    held = np.array(sim.applied_alpha)
    r = sim.step([0.0, bad, 10.0], [math.pi / 2, 0.2, 0.1])
    expected = ref.step([0.0, 0.0, 0.0], held)
    assert r.rejected and not r.clipped and "non-finite" in r.info["reason"]
    np.testing.assert_array_equal(r.applied_force, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(r.applied_alpha, held)
    assert np.all(np.isfinite(r.state.s))
    assert r.state.s.tobytes() == expected.state.s.tobytes()
    r2 = sim.step([0.0, 0.0, 0.0], [math.pi / 2, bad, 0.0])  # NaN angle alone is enough
    assert r2.rejected


def test_out_of_bounds_command__clipped_and_reported(vessel, scenario_config):
    sim = Simulator(vessel, scenario_config)
    sim.reset(seed=0)
    # alpha2 = pi/2 is the centre of thruster 2's forbidden sector (centre -pi/2): the wrap
    # puts it at +pi from the centre, clipped to the upper limit -pi/2 + 17 pi/18 = 4 pi/9
    r = sim.step([150.0, -10.0, 300.0], [math.pi / 2, math.pi / 2, 0.3 + 2 * math.pi])
    assert r.clipped and not r.rejected
    np.testing.assert_array_equal(r.applied_force, [100.0, 0.0, 200.0])
    np.testing.assert_allclose(r.applied_alpha, [math.pi / 2, 4 * math.pi / 9, 0.3], atol=1e-12)
    assert "force" in r.info["reason"] and "angle" in r.info["reason"]
    # a multiple of 2 pi alone is not a clip; a tunnel angle other than pi/2 is
    r = sim.step([0.0, 10.0, 10.0], [math.pi / 2, 0.1 - 2 * math.pi, 0.3 + 4 * math.pi])
    assert not r.clipped
    np.testing.assert_allclose(r.applied_alpha, [math.pi / 2, 0.1, 0.3], atol=1e-12)
    r = sim.step([0.0, 10.0, 10.0], [0.0, 0.1, 0.3])
    assert r.clipped and r.applied_alpha[0] == math.pi / 2
    with pytest.raises(ValueError, match="3 forces"):
        sim.step([0.0, 10.0], [0.0, 0.1, 0.3])


def test_stage_cost__evaluated_on_s_k_and_mode_of_s_k(vessel, scenario_config):
    """From just outside the switch distance, one step enters docking: L is still path mode."""
    sim = Simulator(vessel, scenario_config)
    eta0, nu0 = [21.3 + 6.6, 23.3, math.pi], [3.0, 0.0, 0.0]
    s0 = sim.reset(seed=0, eta0=eta0, nu0=nu0)
    d0 = 6.6**2 + (math.pi - PSI_D) ** 2
    assert d0 > 42.5 and s0.mode is Mode.PATH_FOLLOWING
    # P^ref_0: the closest point of the whole path, brute force on the path samples
    pts = sim.scenario.path.points
    l_hand = float(np.min(np.sum((pts - [27.9, 23.3]) ** 2, axis=1)))
    r = sim.step([0.0, 0.0, 0.0], [math.pi / 2, 0.0, 0.0])
    assert r.breakdown.mode is Mode.PATH_FOLLOWING and r.mode is Mode.DOCKING
    assert r.info["dock_distance_sq"] < 42.5
    assert r.breakdown.path_error == pytest.approx(l_hand, abs=1e-9)
    assert r.breakdown.obstacle == 0.0
    assert r.stage_cost == pytest.approx(l_hand + 1.0 / 1.961, abs=1e-9)
    # next step: docking mode, h uses s_1 and the normalised applied force
    s1 = r.state
    r2 = sim.step([50.0, 0.0, 0.0], [math.pi / 2, 0.0, 0.0])
    err = np.array(s1.eta) - [21.3, 23.3, 8.4]
    err[2] = (err[2] + math.pi) % (2 * math.pi) - math.pi
    h_hand = float(err @ err + np.asarray(s1.nu) @ s1.nu + 0.25)
    assert r2.breakdown.mode is Mode.DOCKING
    assert r2.breakdown.docking == pytest.approx(h_hand, abs=1e-9)


def test_truncation__step_cap_adds_terminal_cost_and_then_step_raises(vessel, scenario_config):
    cfg = dataclasses.replace(scenario_config, step_cap=3, truncation_cost=1234.0)
    sim = Simulator(vessel, cfg)
    sim.reset(seed=0)
    results = [sim.step(*CRUISE) for _ in range(3)]
    assert [r.done for r in results] == [False, False, True]
    last = results[-1]
    assert last.truncated and not last.terminated and last.info["failed"]
    assert last.breakdown.terminal == 1234.0
    b = last.breakdown
    assert last.stage_cost == pytest.approx(1234.0 + b.path_error + b.obstacle + b.singularity)
    assert "terminal_speed" in last.info and results[0].breakdown.terminal == 0.0
    with pytest.raises(RuntimeError, match="done"):
        sim.step(*CRUISE)
    assert sim.reset(seed=0).step == 0 and sim.episode == 2  # reset starts a new episode


@pytest.mark.parametrize(
    ("termination", "u0", "docked"),
    [("pose_and_speed", 0.0, True), ("pose_and_speed", 0.3, False), ("pose_only", 0.3, True)],
)
def test_termination__pose_and_speed_vs_pose_only(vessel, scenario_config, termination, u0, docked):
    cfg = dataclasses.replace(scenario_config, termination=termination)
    sim = Simulator(vessel, cfg)
    sim.reset(seed=0, eta0=[21.3, 23.3, 8.4], nu0=[u0, 0.0, 0.0])
    r = sim.step([0.0, 0.0, 0.0], [math.pi / 2, 0.0, 0.0])
    assert r.terminated is docked and r.done is docked and not r.truncated
    if docked:
        assert r.info["terminal_speed"] == pytest.approx(r.info["speed"])


def test_projection__moves_forward_and_reference_horizon_advances(vessel, scenario_config):
    sim = Simulator(vessel, scenario_config)
    state = sim.reset(seed=0)
    horizon = sim.reference_horizon(60)
    assert horizon.shape == (60, 2)
    np.testing.assert_allclose(horizon[0], sim.reference_point())
    chords = np.linalg.norm(np.diff(horizon, axis=0), axis=1)
    np.testing.assert_allclose(chords, 0.4 * 0.5, rtol=1e-3)  # v_ref dt per step
    last = state.projection
    for _ in range(100):
        r = sim.step(*CRUISE)
        assert r.state.projection >= last and r.info["projection"] == r.state.projection
        last = r.state.projection
    assert last > 15.0
    sim.reset(seed=0, eta0=[21.0, 23.0, 2.0])
    end = sim.reference_horizon(5)
    np.testing.assert_allclose(end[-1], [21.3, 23.3], atol=1e-9)  # clamped at B
    with pytest.raises(ValueError, match="finite"):
        sim.reset(eta0=[0.0, math.nan, 0.0])
