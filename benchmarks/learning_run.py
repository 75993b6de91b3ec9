"""A whole learning run ROS-free (the learner's own experiment driver), judged on held-out seeds.

Runs ``asv_learner.experiment.run_experiment`` with the chosen estimator and step rule on the
ROS-free closed loop, prints the learning curve (exploration-free J on the evaluation seeds
after every update, beside the noisy batch J), then evaluates theta_0 and the final theta on
held-out seeds that neither the training nor the per-update evaluation used.

    .venv/bin/python benchmarks/learning_run.py --updates 13 parameter_space --pairs 6
    .venv/bin/python benchmarks/learning_run.py --updates 13 lstd_dpg --episodes 10

Another vessel: ``--vessel FILE --scenario FILE --length-scale A/B`` (theta_0 scaled as in
``benchmarks/mpc_closed_loop.py``; theta's normalised coordinates are the vessel's).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from estimator_cli import add_estimator_arguments, estimator_from_args
from mpc_closed_loop import ratio

from asv_learner.experiment import (
    ExperimentConfig,
    StepRule,
    UpdateRecord,
    evaluation_seeds,
    heldout_comparison,
    run_experiment,
)
from asv_learner.rollout import ParallelRunner, RolloutSetup
from asv_mpc_controller.theta import THETA, THETA_0, theta_0_for_length_scale


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=13)
    ap.add_argument("--base-seed", type=int, default=0)
    ap.add_argument("--evaluation-episodes", type=int, default=4)
    ap.add_argument("--heldout", type=int, default=8, help="held-out seeds (0: skip)")
    ap.add_argument("--learning-rate", type=float, default=0.01)
    ap.add_argument("--trust-region", type=float, default=0.15)
    ap.add_argument(
        "--step-rule",
        default="trust_region",
        choices=("trust_region", "paper"),
        help="experiment.StepRule: the trust region in z, or the paper's step in theta's units",
    )
    ap.add_argument("--momentum", type=float, default=0.0)
    ap.add_argument("--backtracks", type=int, default=2)
    ap.add_argument("--no-safety", action="store_true")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--vessel", default=None, help="vessel YAML (default: the shipped one)")
    ap.add_argument(
        "--length-scale",
        type=ratio,
        default=None,
        help="theta_0 for a scenario scaled by this number or ratio A/B (1.255/7.62 for "
        "scenario_cybership2.yaml); default: theta_0",
    )
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", default=None)
    add_estimator_arguments(ap)
    args = ap.parse_args()

    estimator = estimator_from_args(args)
    setup = RolloutSetup(vessel_file=args.vessel, scenario_file=args.scenario)
    theta_0 = THETA_0 if args.length_scale is None else theta_0_for_length_scale(args.length_scale)
    config = ExperimentConfig(
        updates=args.updates,
        base_seed=args.base_seed,
        evaluation_episodes=args.evaluation_episodes,
        safety_check=not args.no_safety,
        step=StepRule(
            learning_rate=args.learning_rate,
            trust_region=args.trust_region,
            momentum=args.momentum,
            backtracks=args.backtracks,
            rule=args.step_rule,
        ),
        coordinates=setup.coordinates(),
    )
    print(f"{estimator}\n{config}")
    started = time.perf_counter()

    def show(rec: UpdateRecord) -> None:
        ev = rec.evaluation
        ev_text = "-" if ev is None else f"{ev.mean_cost:.1f} (clearance {ev.min_clearance:.3f})"
        print(
            f"update {rec.update_index}: batch J {rec.batch_cost:.1f}, |g_z| "
            f"{np.linalg.norm(rec.gradient_z):.1f}, step x{rec.step_scale:g} "
            f"({rec.safety[:60]}), evaluation J {ev_text}; "
            f"{time.perf_counter() - started:.0f} s",
            flush=True,
        )

    with ParallelRunner(setup, args.workers) as runner:
        result = run_experiment(runner, estimator, theta_0, config, on_update=show)
        print(f"curve (evaluation J): {np.round(result.curve(), 1).tolist()}")
        theta = result.theta
        print(
            "theta: "
            + ", ".join(f"{n}={v:.4g}" for n, v in zip(THETA.labels(), theta, strict=True))
        )
        report = {"result": result.to_dict(), "wall_s": time.perf_counter() - started}
        if args.heldout:
            cmp = heldout_comparison(runner, theta_0, theta, args.base_seed, args.heldout)
            assert not set(cmp.seeds) & set(
                evaluation_seeds(args.base_seed, args.evaluation_episodes)
            )
            print(cmp.text())
            report["heldout"] = cmp.to_dict()
    print(f"wall time {time.perf_counter() - started:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)


if __name__ == "__main__":
    main()
