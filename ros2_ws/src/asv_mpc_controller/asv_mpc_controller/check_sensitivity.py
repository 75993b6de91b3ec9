"""CLI: compare grad_theta pi (KKT) with central finite differences along a closed-loop episode.

    ./asv run asv_mpc_controller.check_sensitivity --steps 200 --every 20

For every checked state it prints the relative error max|S - FD| / max|FD|, the number of
active and weakly active (degenerate) constraints, and the smallest active multiplier; then the
maximum relative error over the non-degenerate states. Exit status 1 if it exceeds --tol.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.fd_check import compare, finite_difference_sensitivity
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.mpc_config import SolverConfig, load_mpc_config
from asv_mpc_controller.policy import MpcPolicy
from asv_mpc_controller.sensitivity import PolicySensitivity
from asv_mpc_controller.theta import THETA_0
from asv_sim.simulator import Simulator


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="KKT sensitivity vs finite differences")
    ap.add_argument("--steps", type=int, default=200, help="closed-loop steps to run")
    ap.add_argument("--every", type=int, default=20, help="check every n-th state")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rel-step", type=float, default=1e-5, help="FD step relative to |theta|")
    ap.add_argument("--tol", type=float, default=1e-4, help="max relative error allowed")
    ap.add_argument("--mpc-config", default=None)
    args = ap.parse_args(argv)

    vessel = load_vessel()
    scenario_cfg = load_scenario_config()
    scenario = Scenario(scenario_cfg, vessel.radius)
    cfg = load_mpc_config(args.mpc_config)
    tight = dataclasses.replace(
        cfg, solver=SolverConfig(tol=1e-10, acceptable_tol=1e-10, max_iter=300)
    )
    loop = MpcPolicy(vessel, scenario, cfg, compute_sensitivity=False)
    checker = MpcSolver(vessel, scenario, tight)
    sensitivity = PolicySensitivity(checker)
    sim = Simulator(vessel, scenario_cfg)
    state = sim.reset(seed=args.seed)
    worst = 0.0
    checked = 0
    print(f"{'step':>5} {'rel.err':>9} {'abs.err':>9} {'active':>6} {'degen':>5} {'min mult':>9}")
    for k in range(args.steps):
        if k % args.every == 0:
            checker.reset()
            ref = scenario.reference_horizon(
                scenario.path.project(state.s, 0.0, scenario.path.length), cfg.horizon
            )
            sol = checker.solve(state.s, THETA_0, ref)
            if sol.success:
                res = sensitivity.compute(sol)
                fd, ok = finite_difference_sensitivity(
                    checker, state.s, THETA_0, ref, sol, args.rel_step
                )
                cmp = compare(res.matrix, fd, ok)
                flag = "" if res.degenerate == 0 and ok else "  (degenerate: not counted)"
                if not flag:
                    worst = max(worst, cmp.relative_error)
                    checked += 1
                print(
                    f"{k:5d} {cmp.relative_error:9.2e} {cmp.max_abs_error:9.2e} "
                    f"{res.n_active:6d} {res.degenerate:5d} {res.min_active_multiplier:9.2e}{flag}"
                )
            else:
                print(f"{k:5d} solve failed: {sol.status}")
        out = loop.act(state.s)
        result = sim.step(out.force, out.alpha)
        state = result.state
        if result.done:
            break
    print(f"max relative error over {checked} non-degenerate states: {worst:.2e} (tol {args.tol})")
    return 0 if checked > 0 and worst <= args.tol else 1


if __name__ == "__main__":
    sys.exit(main())
