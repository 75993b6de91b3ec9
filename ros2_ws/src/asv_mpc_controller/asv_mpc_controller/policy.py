"""The MPC policy pi_theta(s) with its sensitivity, exploration and failure ladder (ROS-free).

Failure ladder (never a silent bad command): solver not converged / NaN -> the previous
successful plan, shifted one stage per failed step, while it lasts -> zero thrust. Every step
reports its status, iterations and times.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from asv_model.scenario import Scenario
from asv_model.vessel import VesselConfig
from asv_mpc_controller.exploration import Exploration, ExplorationConfig
from asv_mpc_controller.mpc import MpcSolution, MpcSolver
from asv_mpc_controller.mpc_config import MpcConfig
from asv_mpc_controller.sensitivity import PolicySensitivity
from asv_mpc_controller.theta import THETA_0, validate_theta


class CommandSource(IntEnum):
    """Where a command came from (the values of ThrusterCommand.SOURCE_*)."""

    MPC = 0
    SHIFTED_PLAN = 1  # the last successful plan, shifted one stage per failed step
    ZERO_THRUST = 2


class SolveStatus(IntEnum):
    """The MPC solve's outcome (the values of PolicySensitivity.STATUS_*)."""

    SUCCESS = 0
    NOT_CONVERGED = 1  # an iterate, not optimal (or a forced failure of a fault drill)
    NAN = 2  # the iterate has NaN/inf
    EXCEPTION = 3  # the solver raised (an evaluation error): no iterate at all

    @classmethod
    def of(cls, solution: MpcSolution, forced: bool = False) -> SolveStatus:
        if solution.success:
            return cls.SUCCESS
        if solution.raised:
            return cls.EXCEPTION
        if not forced and not solution.finite:
            return cls.NAN
        return cls.NOT_CONVERGED


@dataclass
class PolicyOutput:
    force: np.ndarray  # command f (N)
    alpha: np.ndarray  # command alpha (rad)
    source: CommandSource
    policy_action: np.ndarray  # pi_theta(s) in action coordinates (the fallback's on failure)
    applied_action: np.ndarray  # a = pi + e, projected (== policy_action without exploration)
    sensitivity: np.ndarray  # (n_theta, n_a) grad_theta pi; NaN when invalid
    sensitivity_valid: bool
    status: SolveStatus
    solver_message: str
    iterations: int
    solve_time: float
    sensitivity_time: float
    theta: np.ndarray
    theta_version: int
    solution: MpcSolution | None


# CasADi's symbolic graphs are not thread-safe: two controllers configured at once in one
# process (the in-process mission with W = 2 configures every controller in parallel on a
# MultiThreadedExecutor) crashed it with a segmentation fault in ``jacobian`` (CI, 2026-12-18).
# Building is serialised; solving distinct MPCs in parallel threads is not affected.
_BUILD_LOCK = threading.Lock()


class MpcPolicy:
    def __init__(
        self,
        vessel: VesselConfig,
        scenario: Scenario,
        config: MpcConfig,
        exploration: ExplorationConfig | None = None,
        theta: np.ndarray | None = None,
        compute_sensitivity: bool = True,
    ) -> None:
        self.vessel, self.scenario, self.config = vessel, scenario, config
        with _BUILD_LOCK:  # one MPC graph at a time per process (see _BUILD_LOCK)
            self.solver = MpcSolver(vessel, scenario, config)
            self.sensitivity = PolicySensitivity(self.solver) if compute_sensitivity else None
        self.exploration = Exploration(
            vessel, config.action_coordinates, exploration or ExplorationConfig()
        )
        self._theta = validate_theta(THETA_0 if theta is None else theta)
        self._pending: np.ndarray | None = None
        self.theta_version = 0
        self._forced_failures = 0
        self.reset_episode()

    # --- theta ----------------------------------------------------------------------------
    @property
    def theta(self) -> np.ndarray:
        return self._theta.copy()

    def set_theta(self, theta: np.ndarray) -> None:
        """Validate (raises ValueError with the reason) and apply at the next solve."""
        self._pending = validate_theta(theta)

    def _apply_pending_theta(self) -> None:
        if self._pending is not None:
            self._theta, self._pending = self._pending, None
            self.theta_version += 1

    # --- episodes -------------------------------------------------------------------------
    def reset_episode(self, seed: int | None = None) -> None:
        self.solver.reset()
        self._projection = 0.0
        self._previous_alpha: np.ndarray | None = None
        self.exploration.start_episode(seed)

    def inject_failures(self, count: int) -> None:
        """Treat the next ``count`` solves as failed (fault-injection for tests and drills)."""
        self._forced_failures = max(0, int(count))

    # --- acting ---------------------------------------------------------------------------
    def act(self, state: np.ndarray) -> PolicyOutput:
        state = np.asarray(state, dtype=float)
        if state.shape != (6,) or not np.all(np.isfinite(state)):
            raise ValueError(f"state must be 6 finite numbers, got {state!r}")
        self._apply_pending_theta()
        theta = self._theta
        self._projection = self.scenario.path.project(
            state, self._projection, self.scenario.config.projection_window
        )
        reference = self.scenario.reference_horizon(self._projection, self.config.horizon)
        forced = self._forced_failures > 0
        if forced:  # fault drill: the solver is not called, its result is a failure
            self._forced_failures -= 1
            sol = self.solver.failed_solution("injected failure", state, theta, reference)
        else:
            sol = self.solver.solve(state, theta, reference)
        status = SolveStatus.of(sol, forced)
        sens_time = 0.0
        sens = np.full((theta.size, self.solver.nlp.layout.n_u), np.nan)
        sens_valid = False
        if sol.success:
            policy_action = sol.action
            source = CommandSource.MPC
            if self.sensitivity is not None:
                res = self.sensitivity.compute(sol)
                sens, sens_valid, sens_time = res.matrix, res.valid, res.compute_time
            applied = self.exploration.apply(policy_action)
        else:
            policy_action, source = self._fallback_action()
            applied = policy_action
        self.solver.note_applied(applied)
        force, alpha = self.solver.action_to_polar(applied, self._previous_alpha)
        if not (np.all(np.isfinite(force)) and np.all(np.isfinite(alpha))):  # never NaN out
            force, alpha, source = (
                np.zeros_like(force),
                self._hold_alpha(),
                CommandSource.ZERO_THRUST,
            )
        self._previous_alpha = alpha
        return PolicyOutput(
            force=force,
            alpha=alpha,
            source=source,
            policy_action=policy_action,
            applied_action=applied,
            sensitivity=sens,
            sensitivity_valid=sens_valid,
            status=status,
            solver_message=sol.status,
            iterations=sol.iterations,
            solve_time=sol.solve_time,
            sensitivity_time=sens_time,
            theta=theta.copy(),
            theta_version=self.theta_version,
            solution=sol,
        )

    def _fallback_action(self) -> tuple[np.ndarray, CommandSource]:
        u = self.solver.shifted_plan_input()  # the solver owns the plan (its warm start too)
        if u is not None:
            return self.solver.variables_to_action(u), CommandSource.SHIFTED_PLAN
        if self.config.action_coordinates == "cartesian":
            return np.zeros(self.solver.nlp.layout.n_u), CommandSource.ZERO_THRUST
        zero = self.solver.polar_to_action(np.zeros(self.vessel.n_thrusters), self._hold_alpha())
        return zero, CommandSource.ZERO_THRUST

    def _hold_alpha(self) -> np.ndarray:
        if self._previous_alpha is not None:
            return self._previous_alpha.copy()
        return np.array([t.alpha if t.kind == "tunnel" else 0.0 for t in self.vessel.thrusters])
