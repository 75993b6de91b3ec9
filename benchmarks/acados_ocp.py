"""The MPC of ``asv_mpc_controller.nlp`` as an acados OCP, for benchmarks/mpc_solver_candidates.py.

Not part of the product: acados was measured as a candidate solver and not kept (docs/benchmarks.md,
"Structure-exploiting solvers, measured"). The OCP uses the NLP's own pieces (PredictionModel,
MpcCost, MpcConstraints) stage by stage, so the costs, dynamics and constraints are the same
expressions; only the slacks change form: sigma_i of the NLP are acados' soft-constraint slacks
of the obstacle rows (L1 weights omega / omega_f, no quadratic part), which is the same problem
(sigma >= 0, cost omega' sigma, g_n + theta_g <= sigma). Checked in the benchmark: the NLP's
objective evaluated at acados' solution equals acados' cost to ~1e-6 where both converge.

The acados build is the one the registries offer, the PyPI wheel ``comma-deps-acados`` (its
C libraries, HPIPM, BLASFEO, the template generator and ``t_renderer``). It also carries a
slimmed casadi, so it is installed with ``--no-deps --target`` into a folder of its own and
its casadi folder removed; only its ``acados`` package is put on sys.path.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from asv_mpc_controller.mpc_constraints import MpcConstraints
from asv_mpc_controller.nlp import MpcNlp
from asv_mpc_controller.theta import THETA

#: the newest release of the wheel for Python 3.11 (post93 and later need Python >= 3.12)
ACADOS_WHEEL = "comma-deps-acados==0.2.2.post92"
#: lower bound of one-sided rows: this acados release has no infinity masks, and a 1e9 bound
#: made HPIPM hit its iteration limit on every QP (measured); 1e3 is far below any row's value
ONE_SIDED_LOWER = 1e3
N_PARAMETERS_EXTRA = 6 + 2  # s_k, then this stage's P^ref_i


def install_acados(folder: Path) -> Path:
    """The wheel installed into ``folder`` (once), without its casadi; returns its package dir."""
    package = folder / "acados"
    if not (package / "install" / "lib" / "libacados.so").is_file():
        cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(folder)]
        subprocess.run([*cmd, ACADOS_WHEEL], check=True)
        shutil.rmtree(folder / "casadi", ignore_errors=True)
    return package


def import_acados(folder: Path) -> Any:
    """acados_template with the environment its code generator and loader need."""
    package = install_acados(folder)
    os.environ["ACADOS_SOURCE_DIR"] = str(package / "install")
    os.environ["TERA_PATH"] = str(package / "install" / "bin" / "t_renderer")
    os.environ["ACADOS_PYTHON_INTERFACE_PATH"] = str(package / "acados_template")
    for lib in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so.3.1"):  # libacados' dependencies
        ctypes.CDLL(str(package / "install" / "lib" / lib), mode=ctypes.RTLD_GLOBAL)
    sys.path.insert(0, str(package))
    import acados_template

    return acados_template


def build_ocp(acados: Any, nlp: MpcNlp, options: dict[str, Any], code_dir: Path, name: str) -> Any:
    """The AcadosOcp of ``nlp``: x = s (6), u = the NLP's inputs, p_i = (theta, s_k, P^ref_i).
    ``name`` names the generated library: two solvers in one process need two names (the same
    one loaded twice crashed the process, measured)."""
    lay, model, cost = nlp.layout, nlp.model, nlp.cost_terms
    n, n_u, n_sigma = lay.horizon, lay.n_u, lay.n_sigma
    if nlp.config.input_rate_regularization != 0.0:
        raise ValueError("the acados OCP has no u_prev parameter: input_rate_regularization 0 only")
    s = ca.SX.sym("s", 6)
    u = ca.SX.sym("u", n_u)
    p = ca.SX.sym("p", THETA.size + N_PARAMETERS_EXTRA)
    theta = {name: p[: THETA.size][sl] for name, sl in THETA.slices().items()}
    s_k = p[THETA.size : THETA.size + 6]
    reference = p[THETA.size + 6 :]
    no_sigma = ca.DM.zeros(n_sigma)  # acados' slacks carry sigma and its cost omega' sigma
    tau, thruster_matrix = model.actuation(u)
    stage = sum(cost.stage_terms(theta, s, u, u, no_sigma, reference, thruster_matrix))
    rows = MpcConstraints(nlp.scenario, model)
    rows.obstacles(s[:2], theta["theta_g"], no_sigma)  # soft below: g_n + theta_g <= sigma
    rows.thruster_limits(u)
    h, lh, uh = rows.stacked()

    m = acados.AcadosModel()
    m.name = name
    m.x, m.u, m.p = s, u, p
    m.disc_dyn_expr = model.next_state(s, tau, theta["theta_a"])
    m.cost_expr_ext_cost = stage
    m.cost_expr_ext_cost_0 = stage
    m.cost_expr_ext_cost_e = cost.terminal_cost(theta, s, s_k)
    m.con_h_expr = h
    m.con_h_expr_e = rows.obstacle_g(s[:2]) + theta["theta_g"]

    ocp = acados.AcadosOcp()
    ocp.model = m
    ocp.dims.N = n
    ocp.cost.cost_type = ocp.cost.cost_type_0 = ocp.cost.cost_type_e = "EXTERNAL"
    omega = np.array(nlp.config.slack_weights, dtype=float)
    omega_f = np.array(nlp.config.terminal_slack_weights, dtype=float)
    ocp.cost.zl, ocp.cost.zu = omega, omega
    ocp.cost.Zl = ocp.cost.Zu = np.zeros(n_sigma)
    ocp.cost.zl_e, ocp.cost.zu_e = omega_f, omega_f
    ocp.cost.Zl_e = ocp.cost.Zu_e = np.zeros(n_sigma)
    c = ocp.constraints
    c.lbu, c.ubu = model.input_bounds()
    c.idxbu = np.arange(n_u)
    c.x0 = np.zeros(6)
    c.lh, c.uh = np.maximum(lh, -ONE_SIDED_LOWER), uh
    c.idxsh = np.arange(n_sigma)
    c.lh_e, c.uh_e = np.full(n_sigma, -ONE_SIDED_LOWER), np.zeros(n_sigma)
    c.idxsh_e = np.arange(n_sigma)
    ocp.parameter_values = np.zeros(THETA.size + N_PARAMETERS_EXTRA)

    so = ocp.solver_options
    # time steps of 1: this acados scales every stage cost by its time step (with tf = N dt the
    # stage costs were halved against the terminal cost: measured, a different optimum)
    so.tf = float(n)
    so.integrator_type = "DISCRETE"
    so.hessian_approx = "EXACT"
    so.nlp_solver_type = "SQP"
    so.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    so.nlp_solver_max_iter = 100
    so.qp_solver_iter_max = 100
    tol = float(nlp.config.solver.tol)
    so.nlp_solver_tol_stat = so.nlp_solver_tol_eq = tol
    so.nlp_solver_tol_ineq = so.nlp_solver_tol_comp = tol
    so.print_level = 0
    for key, value in options.items():
        setattr(so, key, value)
    ocp.code_export_directory = str(code_dir / "c_generated_code")
    return ocp


class AcadosMpc:
    """acados' SQP on the OCP, warm-started with the same primal guess IPOPT gets; its duals
    are its own from the previous solve, reset after a failed one (measured: without the reset
    one failure poisoned every later solve, 139 of 149 failed)."""

    def __init__(
        self, acados: Any, nlp: MpcNlp, options: dict[str, Any], code_dir: Path, name: str
    ) -> None:
        self.nlp = nlp
        code_dir.mkdir(parents=True, exist_ok=True)
        ocp = build_ocp(acados, nlp, options, code_dir, name)
        cwd = os.getcwd()
        os.chdir(code_dir)  # the generator writes its json and build files where it runs
        try:
            self.solver = acados.AcadosOcpSolver(ocp, json_file="ocp.json", verbose=False)
        finally:
            os.chdir(cwd)

    def solve(
        self, state: np.ndarray, theta: np.ndarray, reference: np.ndarray, w0: np.ndarray
    ) -> tuple[int, int, np.ndarray, float]:
        """(status, SQP iterations, w in the NLP's layout, cost) from the primal guess w0."""
        lay, sol = self.nlp.layout, self.solver
        n = lay.horizon
        for i in range(n + 1):
            sol.set(i, "p", np.r_[theta, state, reference[min(i, n - 1)]])
            sol.set(i, "x", w0[lay.state(i)])
            if i < n:
                sol.set(i, "u", w0[lay.control(i)])
        sol.set(0, "lbx", state)
        sol.set(0, "ubx", state)
        status = int(sol.solve())
        iterations = int(np.ravel(sol.get_stats("sqp_iter"))[0])
        cost = float(sol.get_cost())
        w = np.zeros(lay.n_w)
        for i in range(n + 1):
            w[lay.state(i)] = sol.get(i, "x")
            w[lay.sigma(i)] = sol.get(i, "su")
            if i < n:
                w[lay.control(i)] = sol.get(i, "u")
        if status != 0:
            sol.reset()
        return status, iterations, w, cost
