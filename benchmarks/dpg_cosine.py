"""LSTD-DPG, old and corrected (issue 24), against the finite-difference truth at theta.

Old: the paper's form (Psi = grad pi e, metric grad pi grad pi^T) on the "physical" exploration
(thrust magnitude and azimuth angle noise, clipped). Corrected: the whitened form
(Psi = grad pi Sigma^+ e, metric grad pi Sigma^+ grad pi^T) on the "gaussian" exploration (known
Sigma_k per step, asv_learner.compatible_dpg). Each estimator runs B independent batches of m
episodes per m (base seed + 100 m + b: disjoint disturbance seeds); per batch the cosine with
the truth and the length ratio |estimate| / |truth|, and the exploration's counts (steps whose
noise was clipped, angle-reduced or projected). Beside them the truth's own noise ceiling: the
cosine between the truth's two halves of seeds (split-half agreement).

Truth: ``./asv run asv_learner.gradient_truth --seeds 0 1 2 3 4 5 6 7 --json fd.json`` at the
same theta (theta_0 by default). Full table (issue 24):

    .venv/bin/python benchmarks/dpg_cosine.py --truth fd.json --m 10 50 100 --batches 3
    .venv/bin/python benchmarks/dpg_cosine.py --m 10 --batches 1 --episodes-only   # no truth
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from typing import Any

import numpy as np

from asv_learner.config import LearnerConfig
from asv_learner.estimators import LstdDpgEstimator
from asv_learner.gradient_truth import FiniteDifferenceGradient, cosine
from asv_learner.rollout import ParallelRunner, RolloutSetup
from asv_mpc_controller.exploration import ExplorationConfig
from asv_mpc_controller.theta import THETA_0

# Exploration.stats: "policy_outside" counts steps where pi itself is outside the admissible
# set ("projected" leaves those moves out: benchmarks/policy_admissible.py)
EXPLORATION_COUNTS = ("steps", "clipped", "angle_reduced", "projected", "policy_outside")


def estimators(critic_target: str, step: str) -> dict[str, LstdDpgEstimator]:
    old_cfg = LearnerConfig()
    new_cfg = LearnerConfig(
        dpg_form="whitened",
        exploration=ExplorationConfig(space="gaussian"),
        critic_target=critic_target,
        dpg_step=step,
    )
    return {
        "old": LstdDpgEstimator(
            exploration=ExplorationConfig(enabled=True, space="physical"), config=old_cfg
        ),
        "corrected": LstdDpgEstimator(
            exploration=dataclasses.replace(new_cfg.exploration, enabled=True),
            config=new_cfg,
        ),
    }


def split_half(truth: FiniteDifferenceGradient) -> float:
    half = len(truth.seeds) // 2
    if half < 1:
        return float("nan")
    return cosine(truth.per_seed[:half].mean(axis=0), truth.per_seed[half:].mean(axis=0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--truth", default=None, help="JSON of asv_learner.gradient_truth")
    ap.add_argument("--episodes-only", action="store_true", help="no truth: counts only")
    ap.add_argument("--m", type=int, nargs="+", default=[10])
    ap.add_argument("--batches", type=int, default=3)
    ap.add_argument("--base-seed", type=int, default=5000)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--critic-target", default="lstd", choices=("lstd", "monte_carlo"))
    ap.add_argument("--step", default="paper", choices=("paper", "natural"))
    ap.add_argument("--only", default=None, choices=("old", "corrected"))
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if args.truth is None and not args.episodes_only:
        ap.error("--truth is required (or --episodes-only)")
    truth = FiniteDifferenceGradient.load(args.truth) if args.truth else None
    theta = truth.theta if truth is not None else THETA_0
    setup = RolloutSetup()
    coords = setup.coordinates()
    rows: list[dict[str, Any]] = []
    if truth is not None:
        print(f"truth: {len(truth.seeds)} seeds, split-half cosine {split_half(truth):+.2f}")
    with ParallelRunner(setup, workers=args.workers) as runner:
        for m in args.m:
            for name, est in estimators(args.critic_target, args.step).items():
                if args.only and name != args.only:
                    continue
                est = dataclasses.replace(est, episodes=m)
                for b in range(args.batches):
                    started = time.perf_counter()
                    specs = est.plan(theta, 1, args.base_seed + 100 * m + b, coords)
                    outcomes = runner.run_many(specs)
                    counts = {
                        k: sum(o.exploration_stats.get(k, 0) for o in outcomes)
                        for k in EXPLORATION_COUNTS
                    }
                    row: dict[str, Any] = {"estimator": name, "m": m, "batch": b, **counts}
                    row["J"] = float(np.mean([o.cost for o in outcomes]))
                    row["xi_sum"] = float(np.mean([o.singularity_cost for o in outcomes]))
                    if truth is not None:
                        g = est.estimate(theta, specs, outcomes, coords).gradient
                        row["cosine"] = cosine(g, truth.gradient)
                        row["length_ratio"] = float(
                            np.linalg.norm(g) / np.linalg.norm(truth.gradient)
                        )
                        row["gradient"] = g.tolist()
                    row["seconds"] = time.perf_counter() - started
                    rows.append(row)
                    print(json.dumps({k: v for k, v in row.items() if k != "gradient"}))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {"rows": rows, "split_half": split_half(truth) if truth else None}, fh, indent=1
            )


if __name__ == "__main__":
    main()
