"""Accuracy and speed of the MPC's fast path against IPOPT, from the same warm starts.

An IPOPT-only closed loop at theta_0 provides, at every step, the state, the reference and the
shifted warm start. From that same warm start three solvers solve the same NLP, interleaved
(machine noise hits them alike): the default solver (interior-point fast path, IPOPT where it
fails), IPOPT at the default tolerance, and IPOPT at tol 1e-12 (the reference). Prints, for the
first two, the deviation of u0 = pi_theta(s) and of the cost from the reference, how often they
are the reference's optimum (|du0| <= 1e-3 N), and their CPU time per solve and its ratio.

    .venv/bin/python benchmarks/mpc_accuracy.py --seeds 0 3 --steps 200
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.mpc_config import load_mpc_config
from asv_mpc_controller.theta import THETA_0
from asv_sim.scenario import Scenario, load_scenario_config
from asv_sim.simulator import Simulator
from asv_sim.vessel import load_vessel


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

    chain = variant(fast_path=False)
    solvers = {
        "default (fast path)": MpcSolver(vessel, scenario, cfg),
        f"IPOPT tol {cfg.solver.tol:g}": variant(fast_path=False),
    }
    reference = variant(fast_path=False, tol=1e-12, acceptable_tol=1e-12, max_iter=500)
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
                        fast = sol.status == "Solve_Succeeded (interior_point)"
                        rows[name].append((du, sol.cost - tight.cost, cpu, fast))
            result = sim.step(step.force, step.alpha)
            state = result.state.s
            if result.done:
                break
    n = len(next(iter(rows.values())))
    print(f"{n} closed-loop states (seeds {args.seeds}); tol 1e-12 reference failed on {skipped}")
    first_cpu = None
    for name, data in rows.items():
        a = np.array(data)
        du, dcost, cpu = a[:, 0], a[:, 1], a[:, 2] * 1e3
        first_cpu = first_cpu or float(np.median(cpu))
        print(
            f"{name}: same optimum (|du0| <= 1e-3 N) on {np.mean(du <= 1e-3):.1%}; |du0| median "
            f"{np.median(du):.1e} p95 {np.percentile(du, 95):.1e} max {du.max():.1e} N; cost - ref"
            f" median {np.median(dcost):.1e} [{dcost.min():.1e}, {dcost.max():.1e}]; cpu median "
            f"{np.median(cpu):.1f} p95 {np.percentile(cpu, 95):.1f} ms (ratio "
            f"{np.median(cpu) / first_cpu:.2f}); fast path converged on {a[:, 3].mean():.1%}"
        )


if __name__ == "__main__":
    main()
