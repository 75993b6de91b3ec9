"""What exploration costs: J with and without action noise on the same disturbance seeds.

Closed-loop episodes at theta_0 (ROS-free) for each exploration setting, each named
``space:std_fraction:angle_std:correlation_time`` (``none`` = no noise), same seeds, same
exploration seeds. Prints mean J, its ratio to no exploration, the sum of xi per episode, the
unsafe episodes (not docked, inside r_n + r0, or docking outside S).

    .venv/bin/python benchmarks/exploration_cost.py --seeds 10 11 12 13 \
        --settings none action:0.05:0:0 physical:0.05:0.05:0 physical:0.05:0.05:10
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from asv_learner.rollout import EpisodeSpec, ParallelRunner
from asv_mpc_controller.exploration import ExplorationConfig
from asv_mpc_controller.theta import THETA_0


def parse(setting: str) -> ExplorationConfig:
    if setting == "none":
        return ExplorationConfig()
    space, std, angle, tau = setting.split(":")
    return ExplorationConfig(
        enabled=True,
        space=space,  # type: ignore[arg-type]
        std_fraction=float(std),
        angle_std=float(angle),
        correlation_time=float(tau),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[10, 11, 12, 13])
    ap.add_argument("--settings", nargs="+", default=["none", "physical:0.05:0.05:0"])
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    settings = [(s, parse(s)) for s in args.settings]
    specs = [
        EpisodeSpec(tuple(THETA_0), seed, exploration=cfg, exploration_seed=1000 + seed, tag=name)
        for name, cfg in settings
        for seed in args.seeds
    ]
    started = time.perf_counter()
    with ParallelRunner(workers=args.workers) as runner:
        outcomes = runner.run_many(specs)
    n = len(args.seeds)
    base = None
    print(f"seeds {args.seeds}; {len(specs)} episodes in {time.perf_counter() - started:.0f} s")
    for k, (name, _) in enumerate(settings):
        block = outcomes[k * n : (k + 1) * n]
        j = np.array([o.cost for o in block])
        base = j.mean() if base is None and name == "none" else base
        ratio = f"{j.mean() / base:.3f}" if base else "-"
        xi = np.mean([o.singularity_cost for o in block])
        unsafe = sum(not o.safe for o in block)
        print(
            f"{name:<24} J {np.round(j, 1).tolist()} mean {j.mean():.1f} (x{ratio} of none); "
            f"sum xi {xi:.1f}; unsafe {unsafe}/{n}; min clearance "
            f"{min(o.min_clearance for o in block):.3f}"
        )


if __name__ == "__main__":
    main()
