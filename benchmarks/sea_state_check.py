"""The sea state's acceptance at theta_0: docked share and J's spread over 20 seeds, ROS-free.

Runs the MPC at theta_0 without exploration on the sea-state scenario (closed loop on the
simulator core, the same core the simulator node runs) and prints per seed the start pose,
the current's direction, J, K and whether it docked safely, then the docked count, mean J and
the coefficient of variation CV = SD / mean of J. The bars (issue 23): docked on >= 90 % of the
seeds and CV >= 5 %.

    .venv/bin/python benchmarks/sea_state_check.py            # 20 held-out seeds of base seed 0
    .venv/bin/python benchmarks/sea_state_check.py --scenario FILE --seeds 20 --workers 2
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

from asv_learner.experiment import evaluate, heldout_seeds
from asv_learner.rollout import ParallelRunner, RolloutSetup
from asv_model.scenario import PACKAGE_DIR, Scenario
from asv_model.vessel import load_vessel
from asv_mpc_controller.theta import THETA_0
from asv_sim.disturbance import Disturbance

SEA_STATE = PACKAGE_DIR / "config" / "scenario_sea_state.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(SEA_STATE))
    ap.add_argument("--seeds", type=int, default=20, help="how many seeds")
    ap.add_argument("--base-seed", type=int, default=0, help="held-out seeds of this base seed")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    setup = RolloutSetup(scenario_file=args.scenario)
    cfg = setup.scenario_config()
    scenario = Scenario(cfg, load_vessel(None).radius)
    disturbance = Disturbance(cfg.disturbance, 0, cfg.dt)
    seeds = heldout_seeds(args.base_seed, args.seeds)
    load = os.getloadavg()
    started = time.perf_counter()
    with ParallelRunner(setup, args.workers) as runner:
        ev = evaluate(runner, THETA_0, seeds, "theta_0")
    wall = time.perf_counter() - started
    rows = []
    for o in ev.outcomes:
        disturbance.reset(o.spec.seed)
        start = scenario.start_pose_for_seed(o.spec.seed)
        rows.append(
            {
                "seed": o.spec.seed,
                "start_pose": start.tolist(),
                "current_direction": disturbance.current_direction,
                "J": o.cost,
                "K": o.steps,
                "docked": o.docked,
                "safe": o.safe,
                "min_clearance": o.min_clearance,
            }
        )
        print(
            f"seed {o.spec.seed:>10}: start ({start[0]:+.2f}, {start[1]:+.2f}, "
            f"{start[2]:.3f}), current {math.degrees(disturbance.current_direction):6.1f} deg, "
            f"J {o.cost:8.1f}, K {o.steps:4d}, docked {o.docked}, safe {o.safe}"
        )
    costs = np.array(ev.costs)
    docked = int(sum(o.docked for o in ev.outcomes))
    mean = float(costs.mean())
    cv = float(costs.std(ddof=1) / mean) if len(costs) > 1 else float("nan")
    ok_docked = docked >= math.ceil(0.9 * len(seeds))
    ok_cv = cv >= 0.05
    print(
        f"docked {docked}/{len(seeds)} (bar >= 90 %: {'met' if ok_docked else 'NOT met'}); "
        f"J mean {mean:.1f}, SD {costs.std(ddof=1):.1f}, CV {100 * cv:.1f} % "
        f"(bar >= 5 %: {'met' if ok_cv else 'NOT met'}); safe "
        f"{sum(o.safe for o in ev.outcomes)}/{len(seeds)}; wall {wall:.0f} s, load at start "
        f"{load[0]:.2f}, at end {os.getloadavg()[0]:.2f}"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {
                    "scenario": args.scenario,
                    "episodes": rows,
                    "docked": docked,
                    "mean": mean,
                    "cv": cv,
                    "wall_s": wall,
                },
                fh,
                indent=1,
            )


if __name__ == "__main__":
    main()
