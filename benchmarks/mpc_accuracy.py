"""Accuracy and speed of the MPC's solver (IPOPT at its default tolerance), from warm starts.

A closed loop at theta_0 provides, at every step, the state, the reference and the shifted warm
start. From that same warm start the default solver and IPOPT at tol 1e-12 (the reference)
solve the same NLP. Prints the default's deviation of u0 = pi_theta(s) and of the cost from the
reference, how often it is the reference's optimum (|du0| <= 1e-3 N), and its CPU time per
solve. (Until the interior-point fast path was removed, this compared it against IPOPT:
docs/benchmarks.md, "The fast path, removed".)

    .venv/bin/python benchmarks/mpc_accuracy.py --seeds 0 3 --steps 200
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.mpc_config import load_mpc_config
from asv_mpc_controller.theta import THETA_0
from asv_sim.simulator import Simulator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 3])
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args()
    vessel = load_vessel()
    scenario_cfg = load_scenario_config()
    scenario = Scenario(scenario_cfg, vessel.radius)
    cfg = load_mpc_config()

    def variant(**solver_fields: object) -> MpcSolver:
        return MpcSolver(
            vessel,
            scenario,
            dataclasses.replace(cfg, solver=dataclasses.replace(cfg.solver, **solver_fields)),
        )

    chain = MpcSolver(vessel, scenario, cfg)
    solvers = {f"default: IPOPT tol {cfg.solver.tol:g}": MpcSolver(vessel, scenario, cfg)}
    reference = variant(tol=1e-12, acceptable_tol=1e-12, max_iter=500)
    rows: dict[str, list[tuple[float, float, float, bool]]] = {name: [] for name in solvers}
    skipped = 0
    for seed in args.seeds:
        sim = Simulator(vessel, scenario_cfg)
        state = sim.reset(seed=seed).s
        chain.reset()
        projection = 0.0
        for _ in range(args.steps):
            projection = scenario.path.project(state, projection, scenario_cfg.projection_window)
            ref = scenario.reference_horizon(projection, cfg.horizon)
            guess = chain.warm_start()
            step = chain.solve(state, THETA_0, ref)
            if guess is not None:
                reference.reset()
                tight = reference.solve(state, THETA_0, ref, guess=guess)
                if not tight.success:
                    skipped += 1
                else:
                    for name, solver in solvers.items():
                        solver.reset()
                        c0 = time.process_time()
                        sol = solver.solve(state, THETA_0, ref, guess=guess)
                        cpu = time.process_time() - c0
                        du = float(np.abs(sol.action - tight.action).max())
                        rows[name].append((du, sol.cost - tight.cost, cpu))
            result = sim.step(step.force, step.alpha)
            state = result.state.s
            if result.done:
                break
    n = len(next(iter(rows.values())))
    print(f"{n} closed-loop states (seeds {args.seeds}); tol 1e-12 reference failed on {skipped}")
    for name, data in rows.items():
        a = np.array(data)
        du, dcost, cpu = a[:, 0], a[:, 1], a[:, 2] * 1e3
        print(
            f"{name}: same optimum (|du0| <= 1e-3 N) on {np.mean(du <= 1e-3):.1%}; |du0| median "
            f"{np.median(du):.1e} p95 {np.percentile(du, 95):.1e} max {du.max():.1e} N; cost - ref"
            f" median {np.median(dcost):.1e} [{dcost.min():.1e}, {dcost.max():.1e}]; cpu median "
            f"{np.median(cpu):.1f} p95 {np.percentile(cpu, 95):.1f} ms"
        )


if __name__ == "__main__":
    main()
