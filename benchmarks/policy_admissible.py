"""Is pi_theta(s), the MPC's own first input before any noise, in the admissible set?

One closed-loop episode (ROS-free: MpcPolicy + Simulator, the default vessel, scenario and MPC
unless overridden), exploration off by default. At every step pi is compared with
``exploration.project_action(pi)``, the input the simulator actually applies (forces clipped to
[f_min, f_max], an azimuth angle in the forbidden sector clipped to its edge by
``wrap_azimuth``). Prints one JSON object:

- ``outside``: steps where max |pi - proj(pi)| > 1e-6 N (``Exploration`` counts these
  ``policy_outside``; until issue 24's fix also ``projected``), ``moved_N`` its max / median;
- per thruster: how many of them for which constraint (tunnel bound, disc ||f|| <= f_max,
  forbidden sector), the distance |pi - proj(pi)| (N), the depth into the wedge (rad), the
  thrust (N), the MPC's own sector constraint at pi (``mpc_sector_g``, scaled units; <= 1e-8,
  IPOPT's bound relaxation, means the MPC counts pi as feasible, so a different set and not a
  tolerance) and the depth of the MPC's smoothed boundary at that thrust
  (arccos(cos h sqrt(1 + eps^2 / ||f||^2)) from the wedge's edge, h its half-angle);
- ``learner``: the steps whose Sigma^+ (space "gaussian" at the given stds, as the whitened
  form takes it) has a zero block for a non-idle azimuth, split into pi outside the sector and
  pi on the disc (margin 0 by construction), and those with Sigma = 0 entirely (Psi_k = 0);
- ``J``, ``K`` and ``J_terms`` (the terms of L), for before/after comparisons.

Issue 24 (pilot base seed 5100 at theta_0: the disturbance and noise seeds are the learner's
``episode_seed(5100, 1, 0)``; about 15 s per episode)::

    .venv/bin/python benchmarks/policy_admissible.py --base-seed 5100
    .venv/bin/python benchmarks/policy_admissible.py --base-seed 5100 --exploration gaussian
    .venv/bin/python benchmarks/policy_admissible.py --seed 0 --theta theta.json --steps

``--mpc-override sector_epsilon_fraction=0.0005`` (repeatable, FIELD=JSON) changes the MPC;
``--steps`` also prints every step where pi is outside.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import casadi as ca
import numpy as np

from asv_learner.compatible_dpg import _precisions
from asv_learner.rollout import RolloutSetup
from asv_learner.seeds import episode_seed
from asv_model.dynamics import polar_to_cartesian
from asv_model.scenario import Scenario
from asv_model.vessel import load_vessel
from asv_mpc_controller.closed_loop import run_episode
from asv_mpc_controller.exploration import (
    ExplorationConfig,
    exploration_covariance,
    project_action,
)
from asv_mpc_controller.mpc_constraints import MpcConstraints
from asv_mpc_controller.policy import MpcPolicy, PolicyOutput
from asv_mpc_controller.theta import THETA_0
from asv_sim.simulator import SimState, Simulator, StepResult

MOVED = 1e-6  # N: Exploration's threshold for "moved by the projection"
IDLE = 1e-6  # N: an azimuth at or below it is not explored


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    arr = np.asarray(values, dtype=float)
    return {"max": float(arr.max()), "median": float(np.median(arr)), "min": float(arr.min())}


class Audit:
    """Step observer: pi(s_k) against the admissible set, the MPC's constraints and Sigma_k."""

    def __init__(self, policy: MpcPolicy, gaussian: ExplorationConfig) -> None:
        self.vessel, self.gaussian = policy.vessel, gaussian
        self.coords = policy.config.action_coordinates
        model = policy.solver.nlp.model
        self.scale = model.forces.force_scale
        self.sector_eps = model.forces.sector_epsilon
        # the MPC's own thruster constraints (disc, sector per azimuth), as the NLP has them
        constraints = MpcConstraints(policy.scenario, model)
        u = ca.SX.sym("u", model.n_u)
        constraints.thruster_limits(u)
        self._g = ca.Function("g", [u], [constraints.stacked()[0]])
        self.rows: list[dict[str, Any]] = []
        self.terms: dict[str, float] = {}  # J split by the terms of L

    def __call__(self, state: SimState, out: PolicyOutput, result: StepResult) -> None:
        for name, value in vars(result.breakdown).items():
            if name != "mode":
                self.terms[name] = self.terms.get(name, 0.0) + float(value)
        pi = np.asarray(out.policy_action, dtype=float)
        proj = project_action(self.vessel, self.coords, pi)
        cov = exploration_covariance(self.vessel, self.coords, self.gaussian, pi)
        prec = _precisions(cov[None])[0]  # Sigma^+ as the whitened form takes it
        g = np.array(self._g(pi / self.scale)).ravel()
        # what the simulator is sent: (f, alpha) of the applied action
        sent = polar_to_cartesian(self.vessel, out.force, out.alpha)
        row: dict[str, Any] = {
            "step": state.step,
            "status": out.solver_message,
            "moved": float(np.max(np.abs(proj - pi), initial=0.0)),
            "command_minus_proj": float(np.max(np.abs(sent - proj), initial=0.0)),
            "sigma_zero": bool(np.all(prec == 0.0)),
            "thrusters": [],
        }
        k = az = 0
        for j, t in enumerate(self.vessel.thrusters):
            if t.kind == "tunnel":
                row["thrusters"].append(
                    {
                        "kind": "tunnel",
                        "distance": abs(float(proj[k] - pi[k])),
                        "sigma_zero": bool(prec[k, k] == 0.0),
                        "idle": False,
                    }
                )
                k += 1
                continue
            fx, fy = float(pi[k]), float(pi[k + 1])
            mag = math.hypot(fx, fy)
            half = math.pi - t.alpha_max  # half-angle of the forbidden wedge
            rel = abs(math.remainder(math.atan2(fy, fx) - t.forbidden_direction, 2 * math.pi))
            # the smoothed constraint's boundary at this thrust, its depth into the wedge
            ratio = math.cos(half) * math.hypot(1.0, self.sector_eps[j] / mag) if mag else 2.0
            row["thrusters"].append(
                {
                    "kind": "azimuth",
                    "thrust": mag,
                    "distance": float(np.hypot(*(proj[k : k + 2] - pi[k : k + 2]))),
                    "disc_excess": mag - t.f_max,
                    "sector_depth": half - rel if mag > 0.0 else 0.0,  # > 0: inside the wedge
                    "mpc_sector_g": float(g[2 * az + 1]),
                    "mpc_boundary_depth": half - math.acos(ratio) if ratio < 1.0 else half,
                    "sigma_zero": bool(np.all(prec[k : k + 2, k : k + 2] == 0.0)),
                    "idle": mag <= IDLE,
                }
            )
            k += 2
            az += 1
        self.rows.append(row)

    def summary(self) -> dict[str, Any]:
        rows = self.rows
        outside = [r for r in rows if r["moved"] > MOVED]
        per: dict[str, Any] = {}
        for i, t in enumerate(self.vessel.thrusters):
            mine = [r["thrusters"][i] for r in rows]
            out_i = [d for d in mine if d["distance"] > MOVED]
            entry: dict[str, Any] = {"outside": len(out_i)}
            if t.kind == "tunnel":
                entry["distance_N"] = _stats([d["distance"] for d in out_i])
                per[t.name] = entry
                continue
            sector = [d for d in out_i if d["sector_depth"] > 0.0]
            disc = [d for d in out_i if d["disc_excess"] > 0.0]
            zero = [d for d in mine if d["sigma_zero"] and not d["idle"]]
            entry.update(
                {
                    "sector": len(sector),
                    "disc": len(disc),
                    "distance_N": _stats([d["distance"] for d in out_i]),
                    "sector_depth_rad": _stats([d["sector_depth"] for d in sector]),
                    "thrust_N": _stats([d["thrust"] for d in sector]),
                    "mpc_sector_g": _stats([d["mpc_sector_g"] for d in sector]),
                    "mpc_feasible": sum(d["mpc_sector_g"] <= 1e-8 for d in sector),
                    "mpc_boundary_depth_rad": _stats([d["mpc_boundary_depth"] for d in sector]),
                    "depth_minus_boundary_rad": _stats(
                        [d["sector_depth"] - d["mpc_boundary_depth"] for d in sector]
                    ),
                    "disc_excess_max_N": max(d["disc_excess"] for d in mine),
                    "sigma_zero": len(zero),
                    "sigma_zero_outside": sum(d["distance"] > MOVED for d in zero),
                    "sigma_zero_on_disc": sum(
                        d["distance"] <= MOVED and d["disc_excess"] > -1e-3 for d in zero
                    ),
                    "idle": sum(d["idle"] for d in mine),
                }
            )
            per[t.name] = entry

        def zero_block(r: dict[str, Any], outside_only: bool | None = None) -> bool:
            return any(
                d["kind"] == "azimuth"
                and d["sigma_zero"]
                and not d["idle"]
                and (outside_only is None or (d["distance"] > MOVED) == outside_only)
                for d in r["thrusters"]
            )

        return {
            "steps": len(rows),
            "outside": len(outside),
            "moved_N": _stats([r["moved"] for r in outside]),
            # exploration off: the simulator is sent proj(pi) (wrap_azimuth clips the angle)
            "command_minus_proj_max_N": max(r["command_minus_proj"] for r in rows),
            "thrusters": per,
            "learner": {
                "sigma_all_zero": sum(r["sigma_zero"] for r in rows),
                "steps_with_a_zero_azimuth_block": sum(zero_block(r) for r in rows),
                "of_which_pi_outside": sum(zero_block(r, True) for r in rows),
                "of_which_only_on_the_disc": sum(
                    zero_block(r) and not zero_block(r, True) for r in rows
                ),
            },
            "solver_status": {
                s: sum(r["status"] == s for r in rows) for s in sorted({r["status"] for r in rows})
            },
        }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--seed", type=int, default=None, help="disturbance seed as given")
    group.add_argument(
        "--base-seed", type=int, default=5100, help="the learner's episode_seed(base, 1, 0)"
    )
    ap.add_argument("--theta", default=None, help="JSON file with theta's list (default theta_0)")
    ap.add_argument("--exploration", default="off", choices=("off", "gaussian"))
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--mpc-override", action="append", default=[], help="FIELD=JSON")
    ap.add_argument("--steps", action="store_true", help="also print the steps pi is outside")
    args = ap.parse_args()

    if args.theta is None:
        theta = THETA_0
    else:
        with open(args.theta) as fh:
            theta = np.asarray(json.load(fh), dtype=float)
    if args.seed is not None:
        seed, noise_seed = args.seed, args.seed
    else:
        seed = episode_seed(args.base_seed, 1, 0)
        noise_seed = episode_seed(args.base_seed, 1, 0, "exploration")
    overrides = tuple(
        (key, json.loads(value)) for key, value in (o.split("=", 1) for o in args.mpc_override)
    )
    setup = RolloutSetup(mpc_overrides=overrides)
    vessel = load_vessel(setup.vessel_file)
    scenario_cfg = setup.scenario_config()
    gaussian = ExplorationConfig(enabled=args.exploration == "gaussian", space="gaussian")
    policy = MpcPolicy(
        vessel,
        Scenario(scenario_cfg, vessel.radius),
        setup.mpc_config(),
        exploration=gaussian,
        theta=theta,
        compute_sensitivity=False,
    )
    audit = Audit(policy, gaussian)
    started = time.perf_counter()
    report = run_episode(
        policy,
        Simulator(vessel, scenario_cfg),
        seed,
        args.max_steps,
        exploration_seed=noise_seed,
        observer=audit,
    )
    summary = audit.summary()
    if gaussian.enabled:  # the command is then proj(pi + e), not proj(pi)
        summary.pop("command_minus_proj_max_N")
    out = {
        "seed": seed,
        "exploration": args.exploration,
        "mpc_overrides": dict(overrides),
        "J": float(report.cost),
        "K": int(report.steps),
        "docked": bool(report.docked),
        "docking_steps_outside_S": int(report.docking_steps_outside_s),
        "solver_failures": int(report.solver_failures),
        "J_terms": audit.terms,
        "exploration_stats": dict(policy.exploration.stats),
        **summary,
        "seconds": time.perf_counter() - started,
    }
    print(json.dumps(out, indent=1))
    if args.steps:
        for r in audit.rows:
            if r["moved"] > MOVED:
                print(json.dumps(r))


if __name__ == "__main__":
    main()
