"""Compare MPC solver variants on the same closed-loop states, interleaved in one run.

A reference closed loop (default variant) records its states; then every variant solves
every recorded state warm-started from its own previous solution, variants interleaved state by
state so machine noise hits them alike. Prints per variant: median/p95 wall and CPU ms per solve,
iterations, and the ratio to the first variant.

    .venv/bin/python benchmarks/mpc_variants.py --steps 150 --variant default \
        --variant 'polar:{"action_coordinates": "polar"}' --variant 'tol6:{"solver": {"tol": 1e-6}}'
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from asv_common.config_io import from_mapping, to_mapping
from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.mpc_config import MpcConfig, load_mpc_config
from asv_mpc_controller.policy import MpcPolicy
from asv_mpc_controller.theta import THETA_0
from asv_sim.simulator import Simulator


def merged(base: MpcConfig, overrides: dict) -> MpcConfig:
    data = to_mapping(base)
    for key, value in overrides.items():
        if isinstance(value, dict):
            data[key].update(value)
        else:
            data[key] = value
    return from_mapping(MpcConfig, data)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--variant", action="append", default=[], help="NAME or NAME:JSON overrides of MpcConfig"
    )
    args = ap.parse_args()
    vessel = load_vessel()
    scenario_cfg = load_scenario_config()
    scenario = Scenario(scenario_cfg, vessel.radius)
    base = load_mpc_config()
    specs = args.variant or ["default"]
    variants = []
    for spec in specs:
        name, _, js = spec.partition(":")
        cfg = merged(base, json.loads(js)) if js else base
        variants.append((name, MpcSolver(vessel, scenario, cfg)))
    # reference closed loop
    policy = MpcPolicy(vessel, scenario, base, compute_sensitivity=False)
    sim = Simulator(vessel, scenario_cfg)
    state = sim.reset(seed=args.seed)
    states, refs = [], []
    proj = 0.0
    for _ in range(args.steps):
        states.append(state.s.copy())
        proj = scenario.path.project(state.s, proj, scenario_cfg.projection_window)
        refs.append(scenario.reference_horizon(proj, base.horizon))
        out = policy.act(state.s)
        res = sim.step(out.force, out.alpha)
        state = res.state
        if res.done:
            break
    stats = {name: {"wall": [], "cpu": [], "it": [], "fail": 0} for name, _ in variants}
    for s, ref in zip(states, refs, strict=True):
        for name, solver in variants:
            c0, t0 = time.process_time(), time.perf_counter()
            sol = solver.solve(s, THETA_0, ref)
            stats[name]["wall"].append(time.perf_counter() - t0)
            stats[name]["cpu"].append(time.process_time() - c0)
            stats[name]["it"].append(sol.iterations)
            stats[name]["fail"] += int(not sol.success)
    first = None
    print(f"{len(states)} closed-loop states, seed {args.seed}")
    for name, _ in variants:
        st = stats[name]
        wall, cpu = np.array(st["wall"]) * 1e3, np.array(st["cpu"]) * 1e3
        med = float(np.median(cpu))
        first = first or med
        print(
            f"{name:>14}: wall median {np.median(wall):6.1f} p95 {np.percentile(wall, 95):6.1f} "
            f"ms | cpu median {med:6.1f} p95 {np.percentile(cpu, 95):6.1f} ms | iterations "
            f"median {np.median(st['it']):4.0f} p95 {np.percentile(st['it'], 95):4.0f} | "
            f"failures {st['fail']} | cpu ratio {med / first:.2f}"
        )


if __name__ == "__main__":
    main()
