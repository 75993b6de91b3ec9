"""MPC solve: IPOPT on the expanded NLP, shifted primal-dual warm start, status surfaced."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from asv_model.dynamics import (
    cartesian_to_polar,
    discrete_dynamics,
    polar_to_cartesian,
    thrust_cartesian,
    thrust_polar,
)
from asv_model.scenario import Scenario
from asv_model.vessel import VesselConfig
from asv_mpc_controller.mpc_config import MpcConfig
from asv_mpc_controller.nlp import N_STATE, MpcNlp
from asv_mpc_controller.oracle import NlpOracle
from asv_mpc_controller.theta import THETA

THETA_A = THETA.slices()["theta_a"]  # theta_a: the additive model force, in p and theta


@dataclass
class MpcSolution:
    """One solve. `action` is u0* = pi_theta(s) in the config's action coordinates (N, rad)."""

    success: bool
    status: str
    iterations: int
    solve_time: float
    action: np.ndarray
    force: np.ndarray
    alpha: np.ndarray
    w: np.ndarray
    lam_g: np.ndarray
    lam_w: np.ndarray
    p: np.ndarray
    cost: float
    finite: bool = True
    stats: dict = field(default_factory=dict)
    raised: bool = False  # the solver raised (an evaluation error): no iterate at all


@dataclass
class _Plan:
    """A primal-dual point to shift (the fields of MpcSolution that `shifted` reads)."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_w: np.ndarray
    p: np.ndarray


class MpcSolver:
    """Solves the MPC for (state, theta, reference); keeps the warm start between calls."""

    def __init__(self, vessel: VesselConfig, scenario: Scenario, config: MpcConfig) -> None:
        self.nlp = MpcNlp(vessel, scenario, config)
        self.vessel, self.scenario, self.config = vessel, scenario, config
        self.forces = self.nlp.forces  # the config's force constants, in N for this vessel
        s = config.solver
        problem = {"x": self.nlp.w, "p": self.nlp.p, "f": self.nlp.f, "g": self.nlp.g}
        self._model = discrete_dynamics(vessel, scenario.config.dt, 1)
        self.library: str | None = None
        self.codegen_error: str | None = None
        if s.codegen:
            from asv_mpc_controller.codegen import CodegenError

            try:
                self.library = str(self._compile(problem))
                problem = self.library  # IPOPT loads the compiled oracle functions
            except CodegenError as exc:  # reported, and the SX virtual machine is used instead
                self.codegen_error = str(exc)
                warnings.warn(f"MPC code generation unavailable: {exc}", stacklevel=2)
        self._codegen = self.library is not None
        self.oracle = NlpOracle(self.nlp, self.library)  # derivatives of the sensitivity
        self._opts_cold = self._ipopt_options(warm=False)
        self._opts_warm = self._ipopt_options(warm=True)
        self._solver_cold = ca.nlpsol("mpc_cold", "ipopt", problem, self._opts_cold)
        self._solver_warm = ca.nlpsol("mpc_warm", "ipopt", problem, self._opts_warm)
        # the warm start: the last good solution and the steps since it (see `warm_start`)
        self._last_good: MpcSolution | None = None
        self._steps_since_good = 0
        self.previous_input: np.ndarray | None = None

    def _compile(self, problem: dict) -> object:
        from asv_mpc_controller.codegen import compiled_nlp
        from asv_mpc_controller.theta import THETA_0

        state = np.r_[self.scenario.config.start_pose, self.scenario.config.start_velocity]
        reference = self.scenario.reference_horizon(0.0, self.config.horizon)
        probe = {
            "x0": self.rollout_guess(state, THETA_0),
            "p": self.nlp.parameters(THETA_0, state, reference),
            "lbx": self.nlp.lbw,
            "ubx": self.nlp.ubw,
            "lbg": self.nlp.lbg,
            "ubg": self.nlp.ubg,
        }
        return compiled_nlp(problem, probe, self.config.solver.codegen_flags)

    def _ipopt_options(self, warm: bool) -> dict:
        s = self.config.solver
        ipopt = {
            "tol": s.tol,
            "acceptable_tol": s.acceptable_tol,
            "acceptable_iter": s.acceptable_iter,
            "max_iter": s.max_iter,
            "print_level": s.print_level,
            "linear_solver": s.linear_solver,
            "mumps_scaling": s.mumps_scaling,
            "mumps_permuting_scaling": s.mumps_permuting_scaling,
            "mu_strategy": s.mu_strategy,
            "fast_step_computation": "yes" if s.fast_step_computation else "no",
            "sb": "yes",
        }
        if warm:
            ipopt.update(
                {
                    "warm_start_init_point": "yes",
                    "mu_init": s.mu_init_warm,
                    "warm_start_bound_push": s.warm_start_push,
                    "warm_start_bound_frac": s.warm_start_push,
                    "warm_start_slack_bound_push": s.warm_start_push,
                    "warm_start_slack_bound_frac": s.warm_start_push,
                    "warm_start_mult_bound_push": s.warm_start_push,
                }
            )
        opts = {"print_time": False, "error_on_fail": False, "ipopt": ipopt}
        if self._codegen:  # the compiled library has no symbolic graph to expand; no lam_p
            opts["calc_lam_p"] = False
        else:
            opts["expand"] = True
        return opts

    # --- warm start -----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the warm start and the previous input (new episode)."""
        self._last_good = None
        self._steps_since_good = 0
        self.previous_input = None

    def note_applied(self, action: np.ndarray) -> None:
        """The action applied after this step's solve: u_prev of the next solve's
        input-rate term (scaled NLP units)."""
        self.previous_input = self.action_to_variables(action)

    def warm_start(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The primal-dual guess of the next solve: the last good solution shifted once per step
        since it, i.e. the previous solution shifted, or after failed steps the failure
        ladder's plan (measured: with a learned theta near an obstacle, cold starts after one
        failure failed 33 times in a row); None (cold start) at an episode's start or when
        that plan is half a horizon old."""
        plan = self._last_good
        if plan is None or self._steps_since_good >= self.nlp.layout.horizon // 2:
            return None
        guess = plan.w, plan.lam_g, plan.lam_w
        for _ in range(self._steps_since_good + 1):
            guess = self.shifted(_Plan(*guess, plan.p))
        return guess

    def shifted_plan_input(self) -> np.ndarray | None:
        """The failure ladder's input (scaled NLP units): the last good plan's input for this
        step, one stage on per step since that plan; None once the plan is used up or when
        there is none (episode start)."""
        plan, k = self._last_good, self._steps_since_good
        if plan is None or not 0 < k < self.nlp.layout.horizon:
            return None
        return plan.w[self.nlp.layout.control(k)]

    def rollout_guess(self, state: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Initial guess: roll the model out with the configured forces and alpha = 0."""
        lay = self.nlp.layout
        force = np.array(self.forces.initial_guess_force, dtype=float)
        alpha = np.zeros(self.vessel.n_thrusters)
        for i, t in enumerate(self.vessel.thrusters):
            if t.kind == "tunnel":
                alpha[i] = t.alpha
        u = self.action_to_variables(self.polar_to_action(force, alpha))
        tau = np.array(self._tau(u)).ravel() + theta[THETA_A]
        w = np.zeros(lay.n_w)
        s = np.asarray(state, dtype=float)
        for i in range(lay.horizon + 1):
            w[lay.state(i)] = s
            if i < lay.horizon:
                w[lay.control(i)] = u
                s = np.array(self._model(s, tau)).ravel()
        return w

    def _tau(self, u: np.ndarray) -> ca.DM:
        scale = self.forces.force_scale
        if self.config.action_coordinates == "cartesian":
            return thrust_cartesian(self.vessel, ca.DM(u) * scale)
        force, alpha = self.variables_to_polar(u)
        return thrust_polar(self.vessel, ca.DM(force), ca.DM(alpha))

    def shifted(self, sol: MpcSolution | _Plan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Primal-dual guess shifted by one stage; the last stage repeats."""
        lay = self.nlp.layout
        n, sw, gw = lay.horizon, lay.stage_w, lay.n_stage_g
        w = sol.w.copy()
        w[: (n - 1) * sw] = sol.w[sw : n * sw]
        # stage n-1: keep its control, state/sigma from the old last stages
        w[lay.state(n - 1)] = sol.w[lay.state(n)]
        w[lay.control(n - 1)] = sol.w[lay.control(n - 1)]
        w[lay.sigma(n - 1)] = sol.w[lay.sigma(n)]
        tau = np.array(self._tau(w[lay.control(n - 1)])).ravel() + sol.p[THETA_A]
        w[lay.state(n)] = np.array(self._model(w[lay.state(n - 1)], tau)).ravel()
        w[lay.sigma(n)] = sol.w[lay.sigma(n)]
        lam_w = sol.lam_w.copy()
        lam_w[: (n - 1) * sw] = sol.lam_w[sw : n * sw]
        lam_g = sol.lam_g.copy()
        lam_g[N_STATE : N_STATE + (n - 1) * gw] = sol.lam_g[N_STATE + gw : N_STATE + n * gw]
        return w, lam_g, lam_w

    def with_measured_state(self, w: np.ndarray, state: np.ndarray) -> np.ndarray:
        """A copy of the guess ``w`` with s_0 = ``state`` and its predicted headings shifted
        by the multiple of 2 pi that makes them continuous with the measured heading: the
        simulator wraps psi to (-pi, pi], and a plan that crosses +-pi would otherwise start
        with a 2 pi jump between s_0 and s_1 that no solver closes (measured: CyberShip II
        overshooting the dock heading past pi, 10 failed solves in a row)."""
        lay = self.nlp.layout
        w = w.copy()
        turns = round((state[2] - w[lay.state(0).start + 2]) / (2 * math.pi))
        if turns:
            psi = [lay.state(i).start + 2 for i in range(lay.horizon + 1)]
            w[psi] += 2 * math.pi * turns
        w[lay.state(0)] = state
        return w

    # --- solve ----------------------------------------------------------------------------
    def solve(
        self,
        state: np.ndarray,
        theta: np.ndarray,
        reference: np.ndarray,
        guess: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> MpcSolution:
        p = self.nlp.parameters(theta, state, reference, self.previous_input)
        args = {
            "p": p,
            "lbx": self.nlp.lbw,
            "ubx": self.nlp.ubw,
            "lbg": self.nlp.lbg,
            "ubg": self.nlp.ubg,
        }
        if guess is None:
            guess = self.warm_start()
        if guess is not None:
            w0, lam_g0, lam_w0 = guess
            w0 = self.with_measured_state(w0, state)
            solver = self._solver_warm
            args.update({"x0": w0, "lam_g0": lam_g0, "lam_x0": lam_w0})
        else:
            solver = self._solver_cold
            args["x0"] = self.rollout_guess(state, theta)
        t0 = time.perf_counter()
        try:
            out = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:  # evaluation errors are surfaced, never hidden
            stats = {"success": False, "return_status": f"exception: {exc}", "iter_count": 0}
            out = None
        solve_time = time.perf_counter() - t0
        if out is None:
            sol = self.failed_solution(stats["return_status"], state, theta, reference)
            sol.solve_time, sol.stats, sol.raised = solve_time, stats, True
            return sol
        w = np.array(out["x"]).ravel()
        return self._solution(
            p,
            w,
            np.array(out["lam_g"]).ravel(),
            np.array(out["lam_x"]).ravel(),
            float(out["f"]),
            bool(stats["success"]),
            str(stats["return_status"]),
            int(stats.get("iter_count", 0)),
            solve_time,
            {k: stats[k] for k in ("return_status", "iter_count", "success") if k in stats},
        )

    def _solution(
        self,
        p: np.ndarray,
        w: np.ndarray,
        lam_g: np.ndarray,
        lam_w: np.ndarray,
        cost: float,
        converged: bool,
        status: str,
        iterations: int,
        solve_time: float,
        stats: dict,
    ) -> MpcSolution:
        lay = self.nlp.layout
        action = self.variables_to_action(w[lay.control(0)])
        finite = bool(np.all(np.isfinite(w)))
        success = converged and finite
        previous = self._last_good if self._steps_since_good == 0 else None
        force, alpha = self.action_to_polar(action, None if previous is None else previous.alpha)
        sol = MpcSolution(
            success=success,
            status=status,
            iterations=iterations,
            solve_time=solve_time,
            action=action,
            force=force,
            alpha=alpha,
            w=w,
            lam_g=lam_g,
            lam_w=lam_w,
            p=p,
            cost=cost,
            finite=finite,
            stats=stats,
        )
        if success:
            self._last_good, self._steps_since_good = sol, 0
        else:
            self._steps_since_good += 1
        return sol

    def failed_solution(
        self, status: str, state: np.ndarray, theta: np.ndarray, reference: np.ndarray
    ) -> MpcSolution:
        """A failed solve's result (all NaN); the warm start falls back to the last good plan."""
        lay, n_thr = self.nlp.layout, self.vessel.n_thrusters
        self._steps_since_good += 1
        return MpcSolution(
            success=False,
            status=status,
            iterations=0,
            solve_time=0.0,
            action=np.full(lay.n_u, np.nan),
            force=np.full(n_thr, np.nan),
            alpha=np.full(n_thr, np.nan),
            w=np.full(lay.n_w, np.nan),
            lam_g=np.full(lay.n_g, np.nan),
            lam_w=np.full(lay.n_w, np.nan),
            p=self.nlp.parameters(theta, state, reference, self.previous_input),
            cost=np.nan,
            finite=False,
        )

    # --- action coordinates ------------------------------------------------------------------
    def variables_to_action(self, u: np.ndarray) -> np.ndarray:
        """Scaled NLP inputs -> action coordinates (forces in N, angles in rad)."""
        a = np.array(u, dtype=float)
        a[self.force_mask] *= self.forces.force_scale
        return a

    def action_to_variables(self, a: np.ndarray) -> np.ndarray:
        u = np.array(a, dtype=float)
        u[self.force_mask] /= self.forces.force_scale
        return u

    @property
    def force_mask(self) -> np.ndarray:
        n_u = self.nlp.layout.n_u
        if self.config.action_coordinates == "cartesian":
            return np.ones(n_u, dtype=bool)
        mask = np.zeros(n_u, dtype=bool)
        mask[: self.vessel.n_thrusters] = True
        return mask

    def variables_to_polar(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.action_to_polar(self.variables_to_action(u))

    def action_to_polar(
        self, a: np.ndarray, previous_alpha: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(f, alpha) of the thruster command for an action."""
        if self.config.action_coordinates == "cartesian":
            return cartesian_to_polar(self.vessel, a, previous_alpha, idle=1e-3)
        v = self.vessel
        force = np.array(a[: v.n_thrusters], dtype=float)
        alpha = np.array([t.alpha for t in v.thrusters], dtype=float)
        k = v.n_thrusters
        for i in v.azimuth_indices:
            alpha[i] = a[k]
            k += 1
        return force, alpha

    def polar_to_action(self, force: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        if self.config.action_coordinates == "cartesian":
            return polar_to_cartesian(self.vessel, force, alpha)
        v = self.vessel
        return np.concatenate([force, [alpha[i] for i in v.azimuth_indices]])

    def predicted_states(self, sol: MpcSolution) -> np.ndarray:
        lay = self.nlp.layout
        return np.array([sol.w[lay.state(i)] for i in range(lay.horizon + 1)])
