"""theta's normalised coordinates on another vessel: the perturbed episodes of one
parameter-space batch, with the vessel's own scale and with the default vessel's, in one run.

On CyberShip II (2 N azimuths) the default vessel's theta_a unit (5 N) makes a perturbation
of sigma = 0.1 a model force of a quarter of its thrust; its own unit (0.025 x f_max) keeps it
at 5 mN. Prints, per variant, each episode's steps, failed solves, docking and J:

    .venv/bin/python benchmarks/theta_scale_vessel.py \\
        --vessel ros2_ws/src/asv_model/asv_model/config/vessel_cybership2.yaml \\
        --scenario ros2_ws/src/asv_model/asv_model/config/scenario_cybership2.yaml \\
        --length-scale 1.255/7.62 --pairs 3 --step-cap 60
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from mpc_closed_loop import ratio

from asv_learner.estimators import ParameterSpaceEstimator
from asv_learner.rollout import ParallelRunner, RolloutSetup
from asv_mpc_controller.theta import (
    DEFAULT_COORDINATES,
    THETA,
    THETA_0,
    theta_0_for_length_scale,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vessel", required=True)
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--length-scale", type=ratio, default=None)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--sigma", type=float, default=ParameterSpaceEstimator.sigma)
    ap.add_argument("--step-cap", type=int, default=60, help="steps per episode (0: scenario)")
    ap.add_argument("--base-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()

    overrides = (("step_cap", args.step_cap),) if args.step_cap else ()
    setup = RolloutSetup(
        vessel_file=args.vessel, scenario_file=args.scenario, scenario_overrides=overrides
    )
    theta = THETA_0 if args.length_scale is None else theta_0_for_length_scale(args.length_scale)
    estimator = ParameterSpaceEstimator(pairs=args.pairs, sigma=args.sigma)
    a = THETA.slices()["theta_a"]
    variants = {"vessel's own scale": setup.coordinates(), "default vessel's": DEFAULT_COORDINATES}
    specs = {
        name: estimator.plan(theta, 1, args.base_seed, coords) for name, coords in variants.items()
    }
    started = time.perf_counter()
    with ParallelRunner(setup, args.workers) as runner:
        outcomes = runner.run_many([s for batch in specs.values() for s in batch])
    print(f"{len(outcomes)} episodes in {time.perf_counter() - started:.0f} s")
    k = 0
    for name, coords in variants.items():
        print(f"\n{name}: theta_a scale {coords.scale[a].tolist()}")
        print("  episode  |d theta_a| (N, N, N m)        steps  failed solves  docked  J")
        failed = steps = 0
        for spec in specs[name]:
            o = outcomes[k]
            k += 1
            d = np.abs(np.asarray(spec.theta)[a] - theta[a])
            print(
                f"  {spec.tag:<14} {np.array2string(d, precision=4):<28} {o.steps:>5}  "
                f"{o.solver_failures:>13}  {o.docked!s:<6}  {o.cost:.1f}"
            )
            failed += o.solver_failures
            steps += o.steps
        print(f"  failed solves: {failed} of {steps} steps ({100 * failed / max(steps, 1):.1f} %)")


if __name__ == "__main__":
    main()
