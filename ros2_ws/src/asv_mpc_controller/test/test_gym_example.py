"""The MPC policy acting in the Gymnasium environment (asv_mpc_controller.gym_example)."""

from __future__ import annotations

import gymnasium
import numpy as np

from asv_mpc_controller.closed_loop import run_episode
from asv_mpc_controller.gym_example import main, mpc_policy_for, rollout
from asv_sim.gym_env import ENV_ID

STEPS = 4


def test_rollout__the_mpc_in_the_env_is_its_closed_loop_on_the_simulator():
    env = gymnasium.make(f"asv_sim.gym_env:{ENV_ID}")
    policy = mpc_policy_for(env)
    result = rollout(env, policy, seed=3, steps=STEPS)
    assert len(result.rewards) == STEPS and result.solver_failures == 0
    assert not (result.terminated or result.truncated)
    assert all(r < 0.0 for r in result.rewards)  # -L, L > 0 away from the dock
    # the same seed and policy on the bare simulator: the same trajectory and cost
    base = env.unwrapped
    report = run_episode(policy, base.sim, seed=3, max_steps=STEPS)
    np.testing.assert_allclose(result.final_observation, report.trajectory[-1], atol=1e-9)
    assert np.isclose(-result.episode_return, report.cost, rtol=1e-9)
    env.close()


def test_main__prints_the_rollout(capsys):
    assert main(["--steps", "2", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert f"{ENV_ID}, seed 1: 2 steps, return -" in out and "0 solver failures" in out
