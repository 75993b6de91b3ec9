"""Structure-exploiting solver candidates against IPOPT, A-B-A on the same closed-loop states.

A closed loop at theta_0 driven by the shipped MPC (IPOPT) provides, at every step, the state,
the reference and the shifted warm start. From that same warm start, per step and in this
order: IPOPT (A), every candidate (B), IPOPT again (A', a second solver object, so that the
drift of this machine's speed within a step cancels), and IPOPT at tol 1e-12 (the reference
optimum, not timed). Prints per solver: CPU per solve (median, p95), iterations, failures, and
how often it is on the reference's optimum (|du0| <= 1e-3 N), with the ratio to IPOPT's CPU.

Candidates (docs/benchmarks.md, "Structure-exploiting solvers, measured"):
- ``acados_convexify`` / ``acados_project``: acados' SQP with the exact Hessian, HPIPM
  (partial condensing to --cond-n stages), Hessian regularisation CONVEXIFY / PROJECT, full
  steps; the OCP is benchmarks/acados_ocp.py. Installs the acados wheel into
  .cache/acados_candidate on first use (pip, PyPI).
- ``fatrop``: CasADi's fatrop plugin (an interior point on the OCP structure, detected from
  the NLP's stage-ordered w and g).
- ``sqp_hpipm``: CasADi's sqpmethod with the hpipm QP plugin on the NLP reordered into the
  OCP layout that plugin takes (s_0 fixed by bounds, sigma_N moved into an extra state).

    .venv/bin/python benchmarks/mpc_solver_candidates.py --seeds 0 --steps 150
    .venv/bin/python benchmarks/mpc_solver_candidates.py --candidates acados_project
    .venv/bin/python benchmarks/mpc_solver_candidates.py --candidates fatrop sqp_hpipm

An acados candidate runs alone in its process (two generated acados solvers, or acados beside
CasADi's own HPIPM and BLASFEO, crashed the process).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
from acados_ocp import AcadosMpc, import_acados

from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.mpc import MpcSolver
from asv_mpc_controller.mpc_config import load_mpc_config
from asv_mpc_controller.nlp import MpcNlp
from asv_mpc_controller.theta import THETA_0
from asv_sim.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]
SAME_OPTIMUM = 1e-3  # N, |du0|_inf against the tol-1e-12 reference
N_INIT = 6  # rows of the initial-state constraint s_0 = s_k at the head of the NLP's g
Guess = tuple[np.ndarray, np.ndarray, np.ndarray]
#: a candidate: (state, reference, guess) -> (converged, iterations, u0 in scaled NLP units)
Candidate = Callable[[np.ndarray, np.ndarray, Guess], tuple[bool, int, np.ndarray]]


def nlp_bounds(nlp: MpcNlp) -> dict[str, np.ndarray]:
    return {"lbx": nlp.lbw, "ubx": nlp.ubw, "lbg": nlp.lbg, "ubg": nlp.ubg}


def fatrop_candidate(chain: MpcSolver) -> Candidate:
    nlp = chain.nlp
    problem = {"x": nlp.w, "p": nlp.p, "f": nlp.f, "g": nlp.g}
    opts = {
        "expand": True,
        "structure_detection": "auto",
        "equality": [bool(e) for e in nlp.lbg == nlp.ubg],
        "print_time": False,
        "fatrop": {"print_level": 0, "tol": chain.config.solver.tol, "max_iter": 150},
    }
    solver = ca.nlpsol("fatrop_candidate", "fatrop", problem, opts)

    def solve(
        state: np.ndarray, reference: np.ndarray, guess: Guess
    ) -> tuple[bool, int, np.ndarray]:
        w0 = chain.with_measured_state(guess[0], state)
        p = nlp.parameters(THETA_0, state, reference, chain.previous_input)
        out = solver(x0=w0, p=p, lam_g0=guess[1], lam_x0=guess[2], **nlp_bounds(nlp))
        stats = solver.stats()
        u0 = np.array(out["x"]).ravel()[nlp.layout.control(0)]
        return bool(stats["success"]), int(stats.get("iter_count", 0)), u0

    return solve


def sqp_hpipm_candidate(chain: MpcSolver) -> Candidate:
    """sqpmethod + hpipm on the NLP reordered so that the plugin's OCP layout holds: s_0 by
    bounds instead of the first 6 rows of g, sigma_N as 3 extra states copied from 3 extra
    controls of stage N-1 (the plugin takes no controls at stage N)."""
    nlp = chain.nlp
    lay = nlp.layout
    n, gw, ns = lay.horizon, lay.n_stage_g, lay.n_sigma
    copy = ca.SX.sym("sigma_n_copy", ns)
    s_n = lay.state(n).start
    w = ca.vertcat(nlp.w[:s_n], copy, nlp.w[s_n:])
    last = N_INIT + (n - 1) * gw  # first row of stage N-1's block in the NLP's g
    g = ca.vertcat(nlp.g[N_INIT : last + 6], nlp.w[lay.sigma(n)] - copy, nlp.g[last + 6 :])
    zeros = np.zeros(ns)
    lbg = np.concatenate([nlp.lbg[N_INIT : last + 6], zeros, nlp.lbg[last + 6 :]])
    ubg = np.concatenate([nlp.ubg[N_INIT : last + 6], zeros, nlp.ubg[last + 6 :]])
    free = np.full(ns, np.inf)
    lbw = np.concatenate([nlp.lbw[:s_n], -free, nlp.lbw[s_n:]])
    ubw = np.concatenate([nlp.ubw[:s_n], free, nlp.ubw[s_n:]])
    qp = {"print_time": False, "error_on_fail": False, "hpipm": {"mode": "robust"}}
    opts = {
        "expand": True,
        "qpsol": "hpipm",
        "qpsol_options": qp,
        "print_time": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "error_on_fail": False,
        "max_iter": 50,
        "tol_pr": chain.config.solver.tol,
        "tol_du": chain.config.solver.tol,
        "convexify_strategy": "regularize",
        "convexify_margin": 1e-7,
    }
    solver = ca.nlpsol("sqp_hpipm", "sqpmethod", {"x": w, "p": nlp.p, "f": nlp.f, "g": g}, opts)

    def solve(
        state: np.ndarray, reference: np.ndarray, guess: Guess
    ) -> tuple[bool, int, np.ndarray]:
        w0 = chain.with_measured_state(guess[0], state)
        x0 = np.concatenate([w0[:s_n], w0[lay.sigma(n)], w0[s_n:]])
        lam_x0 = np.concatenate([guess[2][:s_n], zeros, guess[2][s_n:]])
        lam_x0[:N_INIT] = guess[1][:N_INIT]  # the initial-state rows' multipliers -> s_0's bounds
        lam_g0 = np.concatenate([guess[1][N_INIT : last + 6], zeros, guess[1][last + 6 :]])
        lo, hi = lbw.copy(), ubw.copy()
        lo[:N_INIT] = hi[:N_INIT] = state
        p = nlp.parameters(THETA_0, state, reference, chain.previous_input)
        out = solver(x0=x0, p=p, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg, lam_x0=lam_x0, lam_g0=lam_g0)
        stats = solver.stats()
        u0 = np.array(out["x"]).ravel()[lay.control(0)]
        return bool(stats["success"]), int(stats.get("iter_count", 0)), u0

    return solve


def acados_candidate(chain: MpcSolver, regularize: str, cond_n: int) -> Candidate:
    acados = import_acados(ROOT / ".cache" / "acados_candidate")
    options = {
        "regularize_method": regularize,
        "globalization": "FIXED_STEP",
        "qp_solver_cond_N": cond_n,
    }
    code = ROOT / ".cache" / "acados_candidate" / f"ocp_{regularize.lower()}_{cond_n}"
    mpc = AcadosMpc(acados, chain.nlp, options, code, f"asv_mpc_{regularize.lower()}")

    def solve(
        state: np.ndarray, reference: np.ndarray, guess: Guess
    ) -> tuple[bool, int, np.ndarray]:
        w0 = chain.with_measured_state(guess[0], state)
        status, iterations, w, _ = mpc.solve(state, THETA_0, reference, w0)
        return status == 0, iterations, w[chain.nlp.layout.control(0)]

    return solve


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--cond-n", type=int, default=10, help="acados: partial condensing horizon")
    ap.add_argument(
        "--candidates",
        nargs="+",
        default=["acados_convexify"],
    )
    args = ap.parse_args()
    if any(c.startswith("acados") for c in args.candidates) and len(args.candidates) > 1:
        ap.error(
            "an acados candidate runs alone in its process: two generated acados solvers, or "
            "acados beside CasADi's hpipm/fatrop plugins (two builds of HPIPM and BLASFEO), "
            "crashed it"
        )
    vessel = load_vessel()
    scenario_cfg = load_scenario_config()
    scenario = Scenario(scenario_cfg, vessel.radius)
    cfg = load_mpc_config()
    chain = MpcSolver(vessel, scenario, cfg)
    twin = MpcSolver(vessel, scenario, cfg)  # A' of A-B-A: IPOPT again from the same guess
    tight = dataclasses.replace(cfg.solver, tol=1e-12, acceptable_tol=1e-12, max_iter=500)
    reference_solver = MpcSolver(vessel, scenario, dataclasses.replace(cfg, solver=tight))
    builders: dict[str, Callable[[], Candidate]] = {
        "acados_convexify": lambda: acados_candidate(chain, "CONVEXIFY", args.cond_n),
        "acados_project": lambda: acados_candidate(chain, "PROJECT", args.cond_n),
        "fatrop": lambda: fatrop_candidate(chain),
        "sqp_hpipm": lambda: sqp_hpipm_candidate(chain),
    }
    candidates = {name: builders[name]() for name in args.candidates}
    names = ["IPOPT (A)", *candidates, "IPOPT (A')"]
    rows: dict[str, list[tuple[float, float, int, bool]]] = {name: [] for name in names}
    scale = chain.forces.force_scale
    for seed in args.seeds:
        sim = Simulator(vessel, scenario_cfg)
        state = sim.reset(seed=seed).s
        chain.reset()
        projection = 0.0
        for _ in range(args.steps):
            projection = scenario.path.project(state, projection, scenario_cfg.projection_window)
            ref = scenario.reference_horizon(projection, cfg.horizon)
            guess = chain.warm_start()
            c0 = time.process_time()
            step = chain.solve(state, THETA_0, ref)
            cpu_a = time.process_time() - c0
            if guess is not None:
                reference_solver.reset()
                best = reference_solver.solve(state, THETA_0, ref, guess=guess)
                u_ref = best.w[chain.nlp.layout.control(0)]
                results = {"IPOPT (A)": (cpu_a, step.success, step.iterations, step.w)}
                for name, solve in candidates.items():
                    c0 = time.process_time()
                    ok, iterations, u0 = solve(state, ref, guess)
                    results[name] = (time.process_time() - c0, ok, iterations, u0)
                twin.reset()
                twin.previous_input = chain.previous_input
                c0 = time.process_time()
                again = twin.solve(state, THETA_0, ref, guess=guess)
                results["IPOPT (A')"] = (
                    time.process_time() - c0,
                    again.success,
                    again.iterations,
                    again.w,
                )
                for name, (cpu, ok, iterations, x) in results.items():
                    u0 = x[chain.nlp.layout.control(0)] if x.size > u_ref.size else x
                    du = float(np.abs(u0 - u_ref).max()) * scale if best.success else np.nan
                    rows[name].append((cpu, du, iterations, ok))
            chain.note_applied(step.action)
            result = sim.step(step.force, step.alpha)
            state = result.state.s
            if result.done:
                break
    ipopt_cpu = np.median([r[0] for r in rows["IPOPT (A)"] + rows["IPOPT (A')"]])
    n = len(rows["IPOPT (A)"])
    print(f"{n} closed-loop states (seeds {args.seeds}, theta_0), warm-started from the same guess")
    print(
        "| solver | CPU per solve median / p95 (ms) | ratio to IPOPT (median) | iterations "
        "median / p95 | failed | on the tol-1e-12 optimum |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for name, data in rows.items():
        cpu = np.array([d[0] for d in data]) * 1e3
        du = np.array([d[1] for d in data])
        its = np.array([d[2] for d in data])
        failed = int(sum(not d[3] for d in data))
        same = float(np.mean(du[np.isfinite(du)] <= SAME_OPTIMUM))
        print(
            f"| {name} | {np.median(cpu):.1f} / {np.percentile(cpu, 95):.1f} | "
            f"{np.median(cpu) / (1e3 * ipopt_cpu):.2f} | {np.median(its):.0f} / "
            f"{np.percentile(its, 95):.0f} | {failed} of {n} | {same:.1%} |"
        )


if __name__ == "__main__":
    main()
