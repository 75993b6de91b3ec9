"""Exploration noise: physical coordinates, bounded, correlated in time, off the singularity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_model.dynamics import cartesian_to_polar, polar_to_cartesian
from asv_mpc_controller.exploration import Exploration, ExplorationConfig, _singularity


def _policy_action(vessel, force: list[float], alpha: list[float]) -> np.ndarray:
    return polar_to_cartesian(vessel, np.array(force), np.array(alpha))


def _admissible(vessel, a: np.ndarray) -> bool:
    f, alpha = cartesian_to_polar(vessel, a)
    return bool(
        vessel.f_min[0] - 1e-9 <= a[0] <= vessel.f_max[0] + 1e-9
        and np.all(f <= vessel.f_max + 1e-9)
        and np.all(alpha >= vessel.alpha_min - 1e-9)
        and np.all(alpha <= vessel.alpha_max + 1e-9)
    )


def test_physical__noise_on_thrust_magnitude_and_angle_with_the_configured_std(vessel) -> None:
    cfg = ExplorationConfig(enabled=True, std_fraction=0.05, angle_std=0.05, seed=1)
    ex = Exploration(vessel, "cartesian", cfg)
    alpha = [math.pi / 2, 0.3, -0.3]
    pi = _policy_action(vessel, [10.0, 100.0, 100.0], alpha)
    df, da = [], []
    for _ in range(4000):
        a = ex.apply(pi)
        assert _admissible(vessel, a)
        f, al = cartesian_to_polar(vessel, a)
        df.append(f - [10.0, 100.0, 100.0])
        da.append(np.array(al) - alpha)
    df, da = np.array(df), np.array(da)
    ranges = vessel.f_max - vessel.f_min
    assert np.allclose(df.std(axis=0), 0.05 * ranges, rtol=0.08)
    assert np.allclose(da[:, 1:].std(axis=0), 0.05, rtol=0.08)
    assert np.allclose(da[:, 0], 0.0)  # the tunnel has no angle


def test_physical__an_idle_azimuth_is_not_spun_round(vessel) -> None:
    """At zero thrust the angle keeps the policy's: noise in Cartesian components would
    randomise it (and xi with it)."""
    ex = Exploration(vessel, "cartesian", ExplorationConfig(enabled=True, seed=2))
    pi = _policy_action(vessel, [0.0, 1e-3, 1e-3], [math.pi / 2, 0.4, -0.4])
    moved = 0
    for _ in range(500):
        f, al = cartesian_to_polar(vessel, ex.apply(pi))
        on = f[1:] > 1e-3  # an azimuth clipped back to zero thrust has no angle
        moved += int(on.sum())
        assert np.all(np.abs(np.array(al[1:]) - [0.4, -0.4])[on] < 0.4)
    assert moved > 200


def test_physical__angle_noise_never_doubles_the_singularity(vessel) -> None:
    # both azimuths near sideways: close to the singular configuration
    alpha = np.array([math.pi / 2, -math.pi / 2 + 0.3, math.pi / 2 - 0.3])
    pi = _policy_action(vessel, [0.0, 50.0, 50.0], list(alpha))
    ex = Exploration(vessel, "cartesian", ExplorationConfig(enabled=True, angle_std=0.3, seed=3))
    base = _singularity(vessel, alpha)
    worst = 0.0
    for _ in range(2000):
        _, al = cartesian_to_polar(vessel, ex.apply(pi))
        worst = max(worst, _singularity(vessel, np.array(al)))
    assert worst <= 2.0 * base * (1 + 1e-9)


def test_correlated__lag_one_autocorrelation_is_exp_minus_one_over_tau(vessel) -> None:
    tau = 10.0
    cfg = ExplorationConfig(enabled=True, space="action", correlation_time=tau, seed=4)
    ex = Exploration(vessel, "cartesian", cfg)
    pi = np.array([0.0, 0.0, 0.0, 0.0, 0.0])  # tunnel at 0: far from its bounds
    e = np.array([ex.apply(pi)[0] for _ in range(20000)])
    rho = np.corrcoef(e[:-1], e[1:])[0, 1]
    assert rho == pytest.approx(math.exp(-1 / tau), abs=0.02)
    assert e.std() == pytest.approx(cfg.std_fraction * (vessel.f_max[0] - vessel.f_min[0]), rel=0.1)
    ex.start_episode(seed=5)  # a new episode restarts the noise (no carry-over)
    white = Exploration(
        vessel, "cartesian", ExplorationConfig(enabled=True, space="action", seed=4)
    )
    w = np.array([white.apply(pi)[0] for _ in range(20000)])
    assert abs(np.corrcoef(w[:-1], w[1:])[0, 1]) < 0.03


def test_config__rejects_bad_values() -> None:
    for bad in (
        {"space": "polar"},
        {"angle_std": -1.0},
        {"correlation_time": -1.0},
        {"std_fraction": -0.1},
    ):
        with pytest.raises(Exception, match="exploration"):
            ExplorationConfig(**bad)


def test_gaussian__pi_outside_the_set_is_counted_apart_from_the_noise_leaving_it(vessel) -> None:
    """pi inside a forbidden wedge, as the MPC's smoothed sector constraint admits at low thrust
    (issue 24: 64 of 203 closed-loop steps at theta_0): that azimuth has margin 0, so no noise,
    and its projection is pi's own move ("policy_outside"), not the noise leaving the set
    ("projected": before the fix every such step was counted there, 60 of 202 in the pilot)."""
    cfg = ExplorationConfig(enabled=True, space="gaussian", seed=3)
    ex = Exploration(vessel, "cartesian", cfg)
    j, block = 1, slice(1, 3)  # the starboard azimuth: a = [tunnel, (fx, fy), (fx, fy)]
    t = vessel.thrusters[j]
    alpha = [th.alpha for th in vessel.thrusters]
    # 10 N, 0.03 rad inside the wedge: MPC-feasible (its smoothed boundary is 0.031 rad inside)
    alpha[j] = t.forbidden_direction + (math.pi - t.alpha_max) - 0.03
    pi = _policy_action(vessel, [20.0, 10.0, 100.0], alpha)
    # what the simulator applies: the angle clipped to the allowed range (wrap_azimuth)
    applied = _policy_action(vessel, [20.0, 10.0, 100.0], cartesian_to_polar(vessel, pi)[1])
    n = 500
    moved_elsewhere = 0
    for _ in range(n):
        a = ex.apply(pi)
        assert _admissible(vessel, a)
        np.testing.assert_allclose(a[block], applied[block], atol=1e-12)  # not explored
        moved_elsewhere += int(np.max(np.abs(np.delete(a - pi, np.r_[block]))) > 1e-6)
    assert moved_elsewhere == n  # the tunnel and the other azimuth are explored
    assert ex.stats["projected"] == 0
    assert ex.stats["policy_outside"] == n
    # pi in the set: nothing to count
    inside = _policy_action(vessel, [20.0, 10.0, 100.0], [th.alpha for th in vessel.thrusters])
    ex.start_episode()
    for _ in range(n):
        ex.apply(inside)
    assert ex.stats["policy_outside"] == 0 and ex.stats["projected"] == 0
