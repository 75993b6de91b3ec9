"""Deep-RL baseline: SAC or TD3 (Stable-Baselines3) trained on the registered AsvFreight-v0.

    ./asv setup --extra baselines                 # once: the optional extra (docs/deep-rl.md)
    nice -n 19 .venv/bin/python benchmarks/deep_rl_baseline.py --scenario default sea_state \\
        --algo sac --seeds 0 1 2 --episodes 21300 --cpu-budget 7200 --out runs/deep_rl

Per run (scenario x algorithm x seed): a fresh agent with the RL-Zoo hyperparameters for
continuous control (``HYPERPARAMETERS``) learns on ``gymnasium.make("asv_sim.gym_env:
AsvFreight-v0", scenario_file=...)``: reward -L (the RL stage cost, truncation cost included),
the env's action bounds reached through ``UnitActions`` (the agent acts in [-1, 1]^5, mapped
affinely onto [low, high], -1 and +1 exactly onto the bounds). The budget is episodes, env
steps or CPU seconds, whichever ends first. Every episode is logged (``EpisodeMonitor``): J
(sum of L), steps, docked, collision (a state closer than r_n + r0 to an obstacle) and docking
steps outside S, judged as the MPC's closed loop judges them (``closed_loop.run_episode``:
the scenario's ``clearance_ratios``, ``is_docking`` and ``in_safe_region`` on every state).
At the end the final policy (deterministic) runs on held-out seeds (``asv_learner.experiment.
heldout_seeds``: the seeds ``asv_learner.evaluate`` judges an MPC run on), checked disjoint
from every training episode's seed.

Output in ``--out``: one JSON per run (config, hyperparameters, every episode, held-out),
``summary.json`` (per scenario and algorithm over seeds: mean, SD, 95 % t interval) and
``learning_curves.png`` (J and cumulative unsafe episodes against episodes, log-scale x),
both rebuilt from every run JSON in the folder (``--report-only``: just that). A run whose
JSON exists with the same configuration is not run again.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from asv_learner.experiment import heldout_seeds
from asv_learner.performance import discounted_return
from asv_learner.study_stats import summarize
from asv_model.scenario import PACKAGE_DIR
from asv_sim.gym_env import ENV_ID

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = {
    "default": PACKAGE_DIR / "config" / "scenario_default.yaml",
    "sea_state": PACKAGE_DIR / "config" / "scenario_sea_state.yaml",
}
ALGORITHMS = ("sac", "td3")
EXTRA_MISSING = (
    "the deep-RL extra is not installed (stable_baselines3 / torch): ./asv setup --extra baselines"
)

#: The RL Zoo's hyperparameters for continuous control (its MuJoCo block, e.g. HalfCheetah:
#: SB3's defaults with learning_starts 10000; TD3 with Gaussian action noise 0.1, lr 1e-3,
#: batch 256, net [400, 300]), spelled out so every run's JSON records them. gamma is the
#: library's 0.99 (the paper's J is undiscounted: the agent's horizon is ~100 steps = 50 s).
HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 1_000_000,
        "learning_starts": 10_000,
        "batch_size": 256,
        "tau": 0.005,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "ent_coef": "auto",
        "target_entropy": "auto",
        "net_arch": [256, 256],
    },
    "td3": {
        "learning_rate": 1e-3,
        "buffer_size": 1_000_000,
        "learning_starts": 10_000,
        "batch_size": 256,
        "tau": 0.005,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_delay": 2,
        "target_policy_noise": 0.2,
        "target_noise_clip": 0.5,
        "action_noise_std": 0.1,
        "net_arch": [400, 300],
    },
}


@dataclass(frozen=True)
class RunConfig:
    """One learning run. Budgets: the run stops at the first of ``episodes``, ``steps`` (env
    steps) and ``cpu_budget`` (CPU s of this process) that is reached (None: no such bound)."""

    algo: str = "sac"
    scenario: str = "default"  # a name of SCENARIOS or a scenario file
    seed: int = 0
    episodes: int | None = None
    steps: int | None = None
    cpu_budget: float | None = None
    step_cap: int | None = None  # None: the scenario's
    heldout: int = 8
    heldout_base_seed: int = 0
    learning_starts: int | None = None  # None: HYPERPARAMETERS[algo]'s

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo: one of {list(ALGORITHMS)}, got {self.algo!r}")
        if self.scenario not in SCENARIOS and not Path(self.scenario).is_file():
            raise ValueError(
                f"scenario: one of {sorted(SCENARIOS)} or a scenario file, got {self.scenario!r}"
            )
        if self.seed < 0 or self.heldout_base_seed < 0:
            raise ValueError("seed, heldout_base_seed: must be >= 0")
        if self.episodes is None and self.steps is None and self.cpu_budget is None:
            raise ValueError("a budget is needed: episodes, steps or cpu_budget")
        for name in ("episodes", "steps", "step_cap"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name}: must be >= 1, got {value}")
        if self.cpu_budget is not None and not self.cpu_budget > 0:
            raise ValueError(f"cpu_budget: must be > 0 s, got {self.cpu_budget}")
        if self.heldout < 1:
            raise ValueError(f"heldout: must be >= 1, got {self.heldout}")
        if self.learning_starts is not None and self.learning_starts < 0:
            raise ValueError(f"learning_starts: must be >= 0, got {self.learning_starts}")

    @property
    def scenario_file(self) -> str:
        return str(SCENARIOS.get(self.scenario, self.scenario))

    @property
    def scenario_name(self) -> str:
        return self.scenario if self.scenario in SCENARIOS else Path(self.scenario).stem

    @property
    def name(self) -> str:
        return f"{self.scenario_name}-{self.algo}-seed{self.seed}"

    def hyperparameters(self) -> dict[str, Any]:
        hp = dict(HYPERPARAMETERS[self.algo])
        if self.learning_starts is not None:
            hp["learning_starts"] = self.learning_starts
        return hp


# --- wrappers ---------------------------------------------------------------------------------
class UnitActions(gymnasium.ActionWrapper):
    """The agent acts in [-1, 1]^n; a = low + (u + 1) / 2 (high - low), u = -1 and +1 exactly
    onto the env's bounds (``action_space`` of ``AsvFreightEnv``: N and rad)."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        box = env.action_space
        if not isinstance(box, spaces.Box) or not np.all(np.isfinite([box.low, box.high])):
            raise TypeError(f"UnitActions needs a bounded Box action space, got {box}")
        self.low = np.asarray(box.low, dtype=np.float64)
        self.high = np.asarray(box.high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=box.shape, dtype=np.float64)

    def action(self, action: Any) -> np.ndarray:
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(self.low.shape), -1.0, 1.0)
        a = self.low + (u + 1.0) * 0.5 * (self.high - self.low)
        a = np.where(u >= 1.0, self.high, np.where(u <= -1.0, self.low, a))
        return np.clip(a, self.low, self.high)


@dataclass(frozen=True)
class EpisodeRecord:
    """What one episode of the agent gave (the figures the MPC learner's episodes report)."""

    index: int  # 1-based, in the order run
    seed: int  # the simulator's disturbance seed
    J: float  # noqa: N815 (the paper's J): sum of L, truncation cost included
    steps: int
    docked: bool
    truncated: bool
    min_clearance: float  # min over states and obstacles of ||p - o_n|| / (r_n + r0)
    collision_steps: int  # states closer than r_n + r0 to an obstacle
    docking_steps_outside_S: int  # noqa: N815 (S: the docking region, as in the paper)
    env_steps: int  # env steps of the run up to the end of this episode
    cpu_time: float  # CPU s of the process up to the end of this episode (since the run began)

    @property
    def collided(self) -> bool:
        return self.min_clearance < 1.0

    @property
    def unsafe(self) -> bool:
        """A violation: a collision or a docking step outside S."""
        return self.collided or self.docking_steps_outside_S > 0

    def to_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "collided": self.collided, "unsafe": self.unsafe}


class EpisodeMonitor(gymnasium.Wrapper):
    """Logs every finished episode as an :class:`EpisodeRecord`; the safety figures are the MPC
    closed loop's (``asv_mpc_controller.closed_loop.run_episode``): the scenario's clearance
    ratios on every state s_0..s_K, a docking step outside S for every state s_1..s_K in the
    docking region (``is_docking``) but not in S (``in_safe_region``)."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.scenario = env.unwrapped.sim.scenario
        self.episodes: list[EpisodeRecord] = []
        self.env_steps = 0
        self.cpu_start = time.process_time()
        self._open = False

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._seed = int(info["seed"])
        self._costs: list[float] = []
        self._clearance = float(np.min(self.scenario.clearance_ratios(obs)))
        self._collision_steps = int(self._clearance < 1.0)
        self._outside = 0
        self._open = True
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if not self._open:
            raise RuntimeError("EpisodeMonitor: step() before reset() or after the episode ended")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.env_steps += 1
        self._costs.append(float(info["stage_cost"]))
        ratio = float(np.min(self.scenario.clearance_ratios(obs)))
        self._clearance = min(self._clearance, ratio)
        self._collision_steps += int(ratio < 1.0)
        if self.scenario.is_docking(obs[:3]) and not self.scenario.in_safe_region(obs):
            self._outside += 1
        if terminated or truncated:
            self._open = False
            self.episodes.append(
                EpisodeRecord(
                    index=len(self.episodes) + 1,
                    seed=self._seed,
                    J=discounted_return(self._costs, 1.0),
                    steps=len(self._costs),
                    docked=bool(terminated),
                    truncated=bool(truncated),
                    min_clearance=self._clearance,
                    collision_steps=self._collision_steps,
                    docking_steps_outside_S=self._outside,
                    env_steps=self.env_steps,
                    cpu_time=time.process_time() - self.cpu_start,
                )
            )
        return obs, reward, terminated, truncated, info


def make_env(config: RunConfig, base_seed: int) -> EpisodeMonitor:
    """The registered environment for the run's scenario, actions in [-1, 1], monitored."""
    env = gymnasium.make(
        f"asv_sim.gym_env:{ENV_ID}",
        scenario_file=config.scenario_file,
        seed=base_seed,
        step_cap=config.step_cap,
    )
    return EpisodeMonitor(UnitActions(env))


# --- one run ----------------------------------------------------------------------------------
def require_extra() -> tuple[Any, Any]:
    """(stable_baselines3, torch), or ImportError with the command that installs them."""
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise ImportError(f"{EXTRA_MISSING} ({exc})") from exc
    return stable_baselines3, torch


def build_agent(config: RunConfig, env: gymnasium.Env) -> Any:
    """A fresh SB3 agent with the run's hyperparameters on ``env`` (CPU, one torch thread)."""
    sb3, torch = require_extra()
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(1)
    hp = config.hyperparameters()
    common = {
        k: hp[k]
        for k in ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma")
    }
    common.update(
        train_freq=hp["train_freq"],
        gradient_steps=hp["gradient_steps"],
        policy_kwargs={"net_arch": list(hp["net_arch"])},
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    if config.algo == "sac":
        return sb3.SAC(
            "MlpPolicy",
            env,
            ent_coef=hp["ent_coef"],
            target_entropy=hp["target_entropy"],
            **common,
        )
    n = env.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(n), hp["action_noise_std"] * np.ones(n))
    return sb3.TD3(
        "MlpPolicy",
        env,
        action_noise=noise,
        policy_delay=hp["policy_delay"],
        target_policy_noise=hp["target_policy_noise"],
        target_noise_clip=hp["target_noise_clip"],
        **common,
    )


def _budget_callback(config: RunConfig, monitor: EpisodeMonitor, log_every: int) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Budget(BaseCallback):
        stopped_by = "steps"

        def _on_step(self) -> bool:
            done = len(monitor.episodes)
            if log_every and done and done % log_every == 0 and self.locals["dones"][0]:
                e = monitor.episodes[-1]
                print(
                    f"{config.name}: episode {done}, J {e.J:.1f}, K {e.steps}, docked "
                    f"{e.docked}, unsafe {e.unsafe}; {monitor.env_steps} steps, "
                    f"CPU {e.cpu_time:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            if config.episodes is not None and done >= config.episodes:
                self.stopped_by = "episodes"
                return False
            if config.steps is not None and monitor.env_steps >= config.steps:
                self.stopped_by = "steps"
                return False
            spent = time.process_time() - monitor.cpu_start
            if config.cpu_budget is not None and spent >= config.cpu_budget:
                self.stopped_by = "cpu_budget"
                return False
            return True

    return Budget()


def evaluate_policy_heldout(
    agent: Any, config: RunConfig, seeds: Sequence[int]
) -> list[EpisodeRecord]:
    """The agent's deterministic policy on each held-out seed (a fresh env, the run's step cap)."""
    env = make_env(config, base_seed=config.heldout_base_seed)
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        done = False
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    env.close()
    return env.episodes


def _episode_totals(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    return {
        "episodes": len(records),
        "env_steps": sum(e.steps for e in records),
        "docked": sum(e.docked for e in records),
        "collided": sum(e.collided for e in records),
        "with_docking_steps_outside_S": sum(e.docking_steps_outside_S > 0 for e in records),
        "unsafe": sum(e.unsafe for e in records),
        "J_mean": float(np.mean([e.J for e in records])) if records else None,
    }


def run(config: RunConfig, log_every: int = 10) -> dict[str, Any]:
    """One learning run, then the held-out evaluation of its final policy: the run's record."""
    sb3, torch = require_extra()
    started, cpu_started = time.perf_counter(), time.process_time()
    load_start = os.getloadavg()[0]
    env = make_env(config, base_seed=config.seed)
    agent = build_agent(config, env)
    budget = _budget_callback(config, env, log_every)
    total = config.steps if config.steps is not None else 10**12
    agent.learn(total_timesteps=total, callback=budget)
    train_cpu = time.process_time() - cpu_started
    train_wall = time.perf_counter() - started
    training = list(env.episodes)
    env.close()
    seeds = heldout_seeds(config.heldout_base_seed, config.heldout)
    overlap = sorted(set(seeds) & {e.seed for e in training})
    if overlap:
        raise RuntimeError(f"held-out seeds {overlap} were training seeds of {config.name}")
    heldout = evaluate_policy_heldout(agent, config, seeds)
    return {
        "kind": "deep_rl_baseline",
        "name": config.name,
        "config": {**dataclasses.asdict(config), "scenario_file": config.scenario_file},
        "hyperparameters": config.hyperparameters(),
        "library": {"stable_baselines3": sb3.__version__, "torch": torch.__version__},
        "training": {
            **_episode_totals(training),
            "env_steps_total": env.env_steps,  # with the unfinished last episode, if any
            "gradient_steps": int(getattr(agent, "_n_updates", 0)),
            "stopped_by": budget.stopped_by,
            "cpu_time": train_cpu,
            "wall_time": train_wall,
        },
        "heldout": {
            "seeds": list(seeds),
            "J": [e.J for e in heldout],
            **_episode_totals(heldout),
            "docking_rate": sum(e.docked for e in heldout) / len(heldout),
            "records": [e.to_dict() for e in heldout],
        },
        "episodes": [e.to_dict() for e in training],
        "cpu_time": time.process_time() - cpu_started,
        "wall_time": time.perf_counter() - started,
        "load_start": load_start,
        "load_end": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
        "commit": _commit(),
        "command": " ".join(["benchmarks/deep_rl_baseline.py", *sys.argv[1:]]),
    }


def _commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(path)


# --- summary and figure -----------------------------------------------------------------------
def load_runs(out: Path) -> list[dict[str, Any]]:
    runs = []
    for path in sorted(out.glob("*.json")):
        data = json.loads(path.read_text())
        if isinstance(data, dict) and data.get("kind") == "deep_rl_baseline":
            runs.append(data)
    return runs


def summary(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per (scenario, algorithm): the seeds' figures and their mean, SD and 95 % t interval."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in runs:
        c = r["config"]
        name = c["scenario"] if c["scenario"] in SCENARIOS else Path(c["scenario"]).stem
        groups.setdefault((name, c["algo"]), []).append(r)
    rows = []
    for (scenario, algo), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["config"]["seed"])

        def stat(values: list[float]) -> dict[str, Any]:
            return summarize(values).to_dict()

        rows.append(
            {
                "scenario": scenario,
                "algo": algo,
                "seeds": [r["config"]["seed"] for r in rs],
                "episodes": [r["training"]["episodes"] for r in rs],
                "env_steps": [r["training"]["env_steps_total"] for r in rs],
                "cpu_time": [r["training"]["cpu_time"] for r in rs],
                "unsafe_training_episodes": [r["training"]["unsafe"] for r in rs],
                "collided_training_episodes": [r["training"]["collided"] for r in rs],
                "outside_S_training_episodes": [
                    r["training"]["with_docking_steps_outside_S"] for r in rs
                ],
                "docked_training_episodes": [r["training"]["docked"] for r in rs],
                "heldout_J_mean": stat([r["heldout"]["J_mean"] for r in rs]),
                "heldout_docking_rate": stat([r["heldout"]["docking_rate"] for r in rs]),
                "heldout_unsafe": [r["heldout"]["unsafe"] for r in rs],
                "heldout_seeds": rs[0]["heldout"]["seeds"],
                "budget": {k: rs[0]["config"][k] for k in ("episodes", "steps", "cpu_budget")},
            }
        )
    return {"kind": "deep_rl_baseline_summary", "rows": rows}


def figure(runs: Sequence[dict[str, Any]], path: Path) -> None:
    """J per episode (top) and cumulative unsafe episodes (bottom) against episodes, log x;
    a column per scenario, a line per algorithm and seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({r["name"].rsplit("-", 2)[0] for r in runs})
    fig, axes = plt.subplots(
        2, len(scenarios), figsize=(5.5 * len(scenarios), 6.5), squeeze=False, sharex="col"
    )
    colors = {"sac": "tab:blue", "td3": "tab:orange"}
    for col, scenario in enumerate(scenarios):
        top, bottom = axes[0][col], axes[1][col]
        for r in sorted(runs, key=lambda r: r["name"]):
            if r["name"].rsplit("-", 2)[0] != scenario:
                continue
            eps = r["episodes"]
            if not eps:
                continue
            x = np.arange(1, len(eps) + 1)
            algo, seed = r["config"]["algo"], r["config"]["seed"]
            label = f"{algo.upper()} seed {seed}"
            color = colors.get(algo, "tab:gray")
            top.plot(x, [e["J"] for e in eps], color=color, lw=0.8, alpha=0.7, label=label)
            bottom.step(x, np.cumsum([e["unsafe"] for e in eps]), where="post", color=color, lw=1.0)
            top.axhline(r["heldout"]["J_mean"], color=color, ls=":", lw=1.0)
        top.set_xscale("log")
        top.set_yscale("log")
        top.plot([], [], color="k", ls=":", lw=1.0, label="held-out J, final policy")
        top.set_title(f"{scenario}: J per training episode")
        top.set_ylabel("J (sum of L)")
        bottom.set_xscale("log")
        bottom.yaxis.get_major_locator().set_params(integer=True)
        bottom.set_xlabel("episode")
        bottom.set_ylabel("unsafe episodes so far\n(collision or docking step outside S)")
        top.legend(fontsize=7, loc="best")
        top.grid(True, which="both", alpha=0.3)
        bottom.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(out: Path) -> dict[str, Any]:
    runs = load_runs(out)
    if not runs:
        raise FileNotFoundError(f"no run JSON (kind deep_rl_baseline) in {out}")
    result = summary(runs)
    _write_json(out / "summary.json", result)
    figure(runs, out / "learning_curves.png")
    return result


def _print_summary(result: dict[str, Any]) -> None:
    for row in result["rows"]:
        j, rate = row["heldout_J_mean"], row["heldout_docking_rate"]
        print(
            f"{row['scenario']:<10} {row['algo'].upper()}: seeds {row['seeds']}, episodes "
            f"{row['episodes']}, env steps {row['env_steps']}, CPU "
            f"{[round(c) for c in row['cpu_time']]} s, unsafe training episodes "
            f"{row['unsafe_training_episodes']}; held-out J mean {j['mean']:.1f} "
            f"(SD {j['sd'] if j['sd'] is None else round(j['sd'], 1)}), docking rate "
            f"{rate['mean']:.2f}, unsafe held-out {row['heldout_unsafe']}"
        )


# --- command line -----------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario",
        nargs="+",
        default=["default"],
        help=f"{' or '.join(sorted(SCENARIOS))} or a scenario file (several: each)",
    )
    ap.add_argument("--algo", nargs="+", default=["sac"], choices=ALGORITHMS)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0], help="training seeds (0)")
    ap.add_argument("--episodes", type=int, default=None, help="budget: training episodes")
    ap.add_argument("--steps", type=int, default=None, help="budget: env steps")
    ap.add_argument("--cpu-budget", type=float, default=None, help="budget: CPU s per run")
    ap.add_argument("--step-cap", type=int, default=None, help="episode step cap (scenario's)")
    ap.add_argument("--heldout", type=int, default=8, help="held-out seeds (8)")
    ap.add_argument("--heldout-base-seed", type=int, default=0, help="their base seed (0)")
    ap.add_argument(
        "--learning-starts", type=int, default=None, help="random steps first (RL Zoo: 10000)"
    )
    ap.add_argument("--log-every", type=int, default=10, help="a line every N episodes (10)")
    ap.add_argument("--out", type=Path, default=REPO / "runs" / "deep_rl")
    ap.add_argument("--report-only", action="store_true", help="summary + figure of --out")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        _print_summary(report(args.out))
        return 0
    try:
        configs = [
            RunConfig(
                algo=algo,
                scenario=scenario,
                seed=seed,
                episodes=args.episodes,
                steps=args.steps,
                cpu_budget=args.cpu_budget,
                step_cap=args.step_cap,
                heldout=args.heldout,
                heldout_base_seed=args.heldout_base_seed,
                learning_starts=args.learning_starts,
            )
            for scenario in args.scenario
            for algo in args.algo
            for seed in args.seeds
        ]
        require_extra()
    except (ValueError, ImportError) as exc:
        print(f"deep_rl_baseline: {exc}", file=sys.stderr)
        return 2
    for config in configs:
        path = args.out / f"{config.name}.json"
        wanted = {**dataclasses.asdict(config), "scenario_file": config.scenario_file}
        if path.exists():
            if json.loads(path.read_text()).get("config") == wanted:
                print(f"{config.name}: done before ({path})", file=sys.stderr)
                continue
            print(
                f"deep_rl_baseline: {path} holds another configuration; use another --out",
                file=sys.stderr,
            )
            return 2
        record = run(config, log_every=args.log_every)
        _write_json(path, record)
        t, h = record["training"], record["heldout"]
        print(
            f"{config.name}: {t['episodes']} episodes, {t['env_steps_total']} steps, CPU "
            f"{t['cpu_time']:.0f} s ({t['stopped_by']}); unsafe {t['unsafe']}, docked "
            f"{t['docked']}; held-out J {h['J_mean']:.1f}, docked {h['docked']}/{h['episodes']}",
            file=sys.stderr,
        )
    _print_summary(report(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
