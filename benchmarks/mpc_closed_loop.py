"""Benchmark + acceptance check of the MPC policy at theta_0 on the default scenario.

Runs closed-loop episodes (simulator core, no ROS) and prints, per seed, K, docking, minimum
obstacle clearance ratios, docking steps outside S, solver failures and terminal speed, then
the timing of (solve + sensitivity) per step: median, p95, max, iterations, and the total.

    .venv/bin/python benchmarks/mpc_closed_loop.py --seeds 0 1 2 3 4

CyberShip II on its scaled scenario (README, "CyberShip II"):

    .venv/bin/python benchmarks/mpc_closed_loop.py --seeds 0 \
        --vessel ros2_ws/src/asv_model/asv_model/config/vessel_cybership2.yaml \
        --scenario ros2_ws/src/asv_model/asv_model/config/scenario_cybership2.yaml \
        --length-scale 1.255/7.62
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from asv_common.config_io import from_mapping, to_mapping
from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.closed_loop import run_episode
from asv_mpc_controller.mpc_config import MpcConfig, load_mpc_config
from asv_mpc_controller.policy import MpcPolicy
from asv_mpc_controller.theta import theta_0_for_length_scale
from asv_sim.simulator import Simulator


def ratio(text: str) -> float:
    """A number or a ratio ``A/B`` of two numbers."""
    num, _, den = text.partition("/")
    return float(num) / float(den) if den else float(num)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--mpc-config", default=None, help="MPC YAML (default: shipped)")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--vessel", default=None)
    ap.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="FIELD=JSON",
        help="override MpcConfig fields, e.g. solver='{\"tol\": 1e-6}'",
    )
    ap.add_argument(
        "--length-scale",
        type=ratio,
        default=None,
        help="theta_0 for a scenario scaled by this number or ratio A/B (theta_0_for_length_scale;"
        " 1.255/7.62 for scenario_cybership2.yaml); default: theta_0",
    )
    ap.add_argument("--no-sensitivity", action="store_true")
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--json", default=None, help="write the figures to this file")
    args = ap.parse_args()

    vessel = load_vessel(args.vessel)
    scenario_cfg = load_scenario_config(args.scenario)
    cfg = load_mpc_config(args.mpc_config)
    if args.set:
        data = to_mapping(cfg)
        for item in args.set:
            key, value = item.split("=", 1)
            value = json.loads(value)
            if isinstance(value, dict):
                data[key].update(value)
            else:
                data[key] = value
        cfg = from_mapping(MpcConfig, data)
    t0 = time.perf_counter()
    policy = MpcPolicy(
        vessel,
        Scenario(scenario_cfg, vessel.radius),
        cfg,
        theta=None if args.length_scale is None else theta_0_for_length_scale(args.length_scale),
        compute_sensitivity=not args.no_sensitivity,
    )
    build = time.perf_counter() - t0
    sim = Simulator(vessel, scenario_cfg)
    print(
        f"MPC: {cfg.action_coordinates}, N={cfg.horizon}, n_w={policy.solver.nlp.layout.n_w}, "
        f"n_g={policy.solver.nlp.layout.n_g}; build {build:.2f} s"
    )
    reports, rows = [], []
    for seed in args.seeds:
        t = time.perf_counter()
        r = run_episode(policy, sim, seed, args.max_steps)
        wall = time.perf_counter() - t
        reports.append(r)
        rows.append(
            {
                "seed": seed,
                "K": r.steps,
                "docked": r.docked,
                "accepted": r.accepted,
                "min_clearance": r.min_clearance.round(4).tolist(),
                "docking_steps_outside_S": r.docking_steps_outside_s,
                "solver_failures": r.solver_failures,
                "terminal_speed": r.terminal_speed,
                "J": r.cost,
                "wall_s": wall,
            }
        )
        print(
            f"seed {seed}: K={r.steps} docked={r.docked} accepted={r.accepted} "
            f"clearance={np.round(r.min_clearance, 3).tolist()} "
            f"outside_S={r.docking_steps_outside_s}"
            f" failures={r.solver_failures} v_end={r.terminal_speed:.3f} J={r.cost:.1f} "
            f"wall={wall:.1f}s"
        )
    step = np.concatenate([r.solve_times + r.sensitivity_times for r in reports]) * 1e3
    solve = np.concatenate([r.solve_times for r in reports]) * 1e3
    sens = np.concatenate([r.sensitivity_times for r in reports]) * 1e3
    it = np.concatenate([r.iterations for r in reports])
    summary = {
        "steps": int(step.size),
        "solve_plus_sensitivity_ms": {
            "median": float(np.median(step)),
            "p95": float(np.percentile(step, 95)),
            "max": float(step.max()),
        },
        "solve_ms_median": float(np.median(solve)),
        "sensitivity_ms_median": float(np.median(sens)),
        "iterations": {
            "median": float(np.median(it)),
            "p95": float(np.percentile(it, 95)),
            "max": int(it.max()),
        },
        "total_s": float(step.sum() / 1e3),
        "all_accepted": all(r.accepted for r in reports),
    }
    print(
        f"solve+sensitivity per step: median {summary['solve_plus_sensitivity_ms']['median']:.1f}"
        f" ms, p95 {summary['solve_plus_sensitivity_ms']['p95']:.1f} ms, max "
        f"{summary['solve_plus_sensitivity_ms']['max']:.1f} ms (solve median "
        f"{summary['solve_ms_median']:.1f}, sensitivity median "
        f"{summary['sensitivity_ms_median']:.1f}); iterations median "
        f"{summary['iterations']['median']:.0f}, p95 {summary['iterations']['p95']:.0f}, max "
        f"{summary['iterations']['max']}; total {summary['total_s']:.1f} s over {step.size} steps"
    )
    print(f"all seeds accepted: {summary['all_accepted']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"episodes": rows, "summary": summary}, fh, indent=2)


if __name__ == "__main__":
    main()
