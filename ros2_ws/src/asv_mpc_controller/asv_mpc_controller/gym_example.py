"""Example: the MPC policy acting in the Gymnasium environment ``AsvFreight-v0``.

    ./asv run asv_mpc_controller.gym_example --steps 40 --seed 3 [--scenario-file F]

The policy sees the observation s_k, solves its MPC and commands (f, alpha); the environment
takes that command as its action (``AsvFreightEnv.action_of``) and returns -L. Any Gymnasium
agent or wrapper sits in the same loop in place of the MPC (or around it).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import gymnasium
import numpy as np

from asv_mpc_controller.mpc_config import load_mpc_config
from asv_mpc_controller.policy import MpcPolicy, SolveStatus
from asv_sim.gym_env import ENV_ID, AsvFreightEnv


@dataclass(frozen=True)
class Rollout:
    """What an episode (or its first ``steps``) gave: the rewards, the end, the MPC's solves."""

    rewards: tuple[float, ...]
    terminated: bool
    truncated: bool
    solver_failures: int
    final_observation: np.ndarray

    @property
    def episode_return(self) -> float:
        return float(sum(self.rewards))


def mpc_policy_for(env: gymnasium.Env, mpc_config_file: str | None = None) -> MpcPolicy:
    """The MPC policy (theta_0) on the environment's own vessel and scenario."""
    base: AsvFreightEnv = env.unwrapped  # type: ignore[assignment]
    return MpcPolicy(
        base.vessel, base.sim.scenario, load_mpc_config(mpc_config_file), compute_sensitivity=False
    )


def rollout(env: gymnasium.Env, policy: MpcPolicy, seed: int, steps: int | None = None) -> Rollout:
    """Run ``policy`` in ``env`` from ``reset(seed=seed)`` for ``steps`` steps (None: until
    the episode ends)."""
    base: AsvFreightEnv = env.unwrapped  # type: ignore[assignment]
    obs, _ = env.reset(seed=seed)
    policy.reset_episode()
    rewards: list[float] = []
    terminated = truncated = False
    failures = 0
    while not (terminated or truncated) and (steps is None or len(rewards) < steps):
        out = policy.act(obs)
        failures += int(out.status != SolveStatus.SUCCESS)
        action = base.action_of(out.force, out.alpha)
        obs, reward, terminated, truncated, _ = env.step(action)
        rewards.append(float(reward))
    return Rollout(tuple(rewards), terminated, truncated, failures, obs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=None, help="stop after this many (default: end)")
    ap.add_argument("--seed", type=int, default=0, help="the episode's disturbance seed")
    ap.add_argument("--scenario-file", default=None)
    ap.add_argument("--vessel-file", default=None)
    ap.add_argument("--mpc-config", default=None, help="MPC config YAML (default: shipped)")
    args = ap.parse_args(argv)
    if args.steps is not None and args.steps < 1:
        ap.error("--steps must be >= 1")
    env = gymnasium.make(
        f"asv_sim.gym_env:{ENV_ID}", scenario_file=args.scenario_file, vessel_file=args.vessel_file
    )
    policy = mpc_policy_for(env, args.mpc_config)
    result = rollout(env, policy, args.seed, args.steps)
    env.close()
    end = "docked" if result.terminated else "step cap" if result.truncated else "stopped"
    print(
        f"{ENV_ID}, seed {args.seed}: {len(result.rewards)} steps, return "
        f"{result.episode_return:.3f} (-J), {end}, {result.solver_failures} solver failures"
    )
    return 0


__all__ = ["Rollout", "main", "mpc_policy_for", "rollout"]

if __name__ == "__main__":
    raise SystemExit(main())
