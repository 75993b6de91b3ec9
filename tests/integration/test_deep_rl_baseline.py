"""benchmarks/deep_rl_baseline.py: its wrappers on the registered environment (always) and a
few hundred steps of SAC and TD3 training end to end (only with the deep-RL extra installed:
``./asv setup --extra baselines``; skipped with the reason otherwise)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from asv_learner.experiment import heldout_seeds
from asv_sim.gym_env import ENV_ID

REPO = Path(__file__).resolve().parents[2]


def _load_benchmark():
    path = REPO / "benchmarks" / "deep_rl_baseline.py"
    spec = importlib.util.spec_from_file_location("deep_rl_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve their module by name
    spec.loader.exec_module(module)
    return module


drl = _load_benchmark()


def test_unit_actions__minus_one_and_one_are_exactly_the_env_bounds():
    env = drl.make_env(drl.RunConfig(steps=1, step_cap=5), base_seed=0)
    assert env.spec.id == ENV_ID  # the registered environment
    inner = env.unwrapped
    low, high = inner.action_space.low, inner.action_space.high
    wrapper = env.env
    assert isinstance(wrapper, drl.UnitActions)
    n = low.size
    assert env.action_space.shape == (n,) and np.all(env.action_space.low == -1.0)
    np.testing.assert_array_equal(wrapper.action(-np.ones(n)), low)
    np.testing.assert_array_equal(wrapper.action(np.ones(n)), high)
    np.testing.assert_allclose(wrapper.action(np.zeros(n)), (low + high) / 2, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(wrapper.action(3 * np.ones(n)), high)  # outside: clipped
    # the full-range action reaches the simulator unclipped
    env.reset(seed=1)
    _, _, _, _, info = env.step(np.ones(n))
    assert not info["clipped"]
    np.testing.assert_array_equal(info["applied_force"], high[: inner.vessel.n_thrusters])
    with pytest.raises(ValueError, match="budget"):
        drl.RunConfig()
    with pytest.raises(ValueError, match="algo"):
        drl.RunConfig(algo="ppo", steps=1)
    with pytest.raises(ValueError, match="scenario"):
        drl.RunConfig(scenario="no_such_scenario", steps=1)


def test_episode_monitor__J_steps_and_the_closed_loops_safety_figures():
    env = drl.make_env(drl.RunConfig(steps=1, step_cap=6), base_seed=0)
    inner = env.unwrapped
    scenario = inner.sim.scenario
    low, high = inner.action_space.low, inner.action_space.high
    idle = 2.0 * (0.0 - low) / (high - low) - 1.0  # zero thrust, angles 0, in unit coordinates
    np.testing.assert_allclose(env.env.action(idle), 0.0, atol=1e-12)
    # 1) the scenario's start: no violation in 6 steps; J is minus the return
    env.reset(seed=3)
    rewards = [env.step(idle)[1] for _ in range(6)]
    first = env.episodes[-1]
    assert first.steps == 6 and first.truncated and not first.docked
    assert first.J == pytest.approx(-sum(rewards), rel=1e-12)
    assert first.J > scenario.config.truncation_cost  # the truncation cost is in J
    assert not first.unsafe and first.min_clearance > 1.0 and first.seed == 3
    # 2) a start on an obstacle: a collision on every state
    center = scenario.obstacle_centers[0]
    env.reset(seed=4, options={"eta0": [center[0], center[1], 0.0], "nu0": [0.0] * 3})
    for _ in range(6):
        env.step(idle)
    hit = env.episodes[-1]
    assert hit.collided and hit.unsafe and hit.collision_steps == 7  # s_0..s_6
    assert hit.docking_steps_outside_S == 0
    # 3) a start near the dock but outside S: every docking state counts
    dock = scenario.dock_pose
    eta0 = [dock[0] - 5.0, dock[1] + 2.0, dock[2]]
    assert scenario.is_docking(np.array(eta0)) and not scenario.in_safe_region(np.array(eta0))
    env.reset(seed=5, options={"eta0": eta0, "nu0": [0.0] * 3})
    for _ in range(6):
        env.step(idle)
    outside = env.episodes[-1]
    assert outside.docking_steps_outside_S == 6 and outside.unsafe and not outside.collided
    assert [e.index for e in env.episodes] == [1, 2, 3] and env.env_steps == 18


def test_training__a_few_hundred_steps_end_to_end_then_held_out(tmp_path, capsys):
    pytest.importorskip(
        "stable_baselines3", reason=f"{drl.EXTRA_MISSING}: the training is not tested"
    )
    pytest.importorskip("torch", reason=f"{drl.EXTRA_MISSING}: the training is not tested")
    argv = ["--algo", "sac", "td3", "--steps", "200", "--step-cap", "100"]
    argv += ["--learning-starts", "100", "--heldout", "1", "--out", str(tmp_path)]
    assert drl.main(argv) == 0
    heldout = list(heldout_seeds(0, 1))
    for algo in ("sac", "td3"):
        record = json.loads((tmp_path / f"default-{algo}-seed0.json").read_text())
        training, episodes = record["training"], record["episodes"]
        assert training["stopped_by"] == "steps" and training["env_steps_total"] == 200
        assert training["episodes"] == len(episodes) == 2  # step cap 100: both truncated
        assert training["gradient_steps"] >= 50  # it learned (after 100 random steps)
        assert training["cpu_time"] > 0
        assert [e["steps"] for e in episodes] == [100, 100]
        assert all(e["J"] > 10_000.0 for e in episodes)  # truncation cost included
        assert record["hyperparameters"]["learning_starts"] == 100
        assert record["hyperparameters"]["gamma"] == drl.HYPERPARAMETERS[algo]["gamma"]
        h = record["heldout"]
        assert h["seeds"] == heldout and h["episodes"] == 1 and 1 <= h["env_steps"] <= 100
        assert not set(h["seeds"]) & {e["seed"] for e in episodes}
        assert h["docking_rate"] == h["docked"] / 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [(r["scenario"], r["algo"]) for r in summary["rows"]] == [
        ("default", "sac"),
        ("default", "td3"),
    ]
    assert (tmp_path / "learning_curves.png").stat().st_size > 10_000
    # the same command again runs nothing (the runs' JSON exist with this configuration)
    capsys.readouterr()
    assert drl.main(argv) == 0
    assert capsys.readouterr().err.count("done before") == 2
