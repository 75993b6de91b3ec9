"""The parametrised MPC of paper eqs. ``mpc``/``approx`` as one CasADi SX NLP, built once.

The pieces, one file each: the prediction model F_theta and its inputs (``mpc_model``), the
cost Omega_theta term by term (``mpc_cost``), the constraints block by block
(``mpc_constraints``) and the index bookkeeping of w, g and p (``nlp_layout``). This module
puts them together stage by stage. NLP parameters p = (theta, s_k, P^ref_0..N-1, u_prev):
changing theta never rebuilds anything (u_prev, the input applied at the previous step,
enters only the optional input-rate term).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from asv_model.scenario import Scenario
from asv_model.vessel import VesselConfig
from asv_mpc_controller.mpc_config import MpcConfig, force_constants
from asv_mpc_controller.mpc_constraints import MpcConstraints
from asv_mpc_controller.mpc_cost import MpcCost
from asv_mpc_controller.mpc_model import PredictionModel
from asv_mpc_controller.nlp_layout import N_STATE, NlpLayout
from asv_mpc_controller.theta import THETA

__all__ = ["N_STATE", "MpcNlp", "NlpLayout"]


class MpcNlp:
    """Symbolic NLP (w, p, f, g) + bounds of one vessel, scenario and MPC formulation."""

    def __init__(self, vessel: VesselConfig, scenario: Scenario, config: MpcConfig) -> None:
        self.vessel = vessel
        self.scenario = scenario
        self.config = config
        self.forces = force_constants(config, vessel)  # the config's fractions, in N
        self.model = PredictionModel(vessel, config, self.forces, scenario.config.dt)
        self.cost_terms = MpcCost(scenario, config, self.model)
        constraints = MpcConstraints(scenario, self.model)
        n = config.horizon
        lay = NlpLayout(
            n, self.model.n_u, len(scenario.obstacle_radii), constraints.per_stage(), THETA.size
        )
        self.layout = lay

        w = ca.SX.sym("w", lay.n_w)
        p = ca.SX.sym("p", lay.n_p)
        theta = {name: p[lay.p_theta][sl] for name, sl in THETA.slices().items()}
        s_k = p[lay.p_state]
        p_ref = ca.reshape(p[lay.p_reference], 2, n)
        u_prev = p[lay.p_previous_input]

        constraints.initial_state(w[lay.state(0)], s_k)
        cost = 0
        for i in range(n):
            s_i = w[lay.state(i)]
            u_i = w[lay.control(i)]
            sig_i = w[lay.sigma(i)]
            tau, thruster_matrix = self.model.actuation(u_i)
            predicted = self.model.next_state(s_i, tau, theta["theta_a"])  # eq. mpc_1
            constraints.dynamics(w[lay.state(i + 1)], predicted)
            constraints.obstacles(s_i[:2], theta["theta_g"], sig_i)  # eq. mpc_4
            constraints.thruster_limits(u_i)
            u_before = u_prev if i == 0 else w[lay.control(i - 1)]
            for term in self.cost_terms.stage_terms(
                theta, s_i, u_i, u_before, sig_i, p_ref[:, i], thruster_matrix
            ):
                cost += term
        s_n = w[lay.state(n)]
        sig_n = w[lay.sigma(n)]
        constraints.obstacles(s_n[:2], theta["theta_g"], sig_n)
        cost += self.cost_terms.terminal_terms(theta, s_n, sig_n, s_k)  # eq. mpc_cost

        self.w, self.p, self.f = w, p, cost
        self.g, self.lbg, self.ubg = constraints.stacked()
        assert self.g.numel() == lay.n_g, (self.g.numel(), lay.n_g)
        self.lbw, self.ubw = self._variable_bounds()

    def _variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Input boxes (eqs. ``mpc_2``/``mpc_3``) and sigma >= 0 (eq. ``mpc_6``)."""
        lay = self.layout
        lbw = np.full(lay.n_w, -np.inf)
        ubw = np.full(lay.n_w, np.inf)
        u_lo, u_hi = self.model.input_bounds()
        for i in range(lay.horizon):
            lbw[lay.control(i)] = u_lo
            ubw[lay.control(i)] = u_hi
        for i in range(lay.horizon + 1):
            lbw[lay.sigma(i)] = 0.0
        return lbw, ubw

    def parameters(
        self,
        theta: np.ndarray,
        state: np.ndarray,
        reference: np.ndarray,
        previous_input: np.ndarray | None = None,
    ) -> np.ndarray:
        """p = (theta, s_k, P^ref, u_prev) with reference of shape (N, 2); ``previous_input``
        (the decision variables' scaled units) defaults to zero thrust."""
        u_prev = np.zeros(self.layout.n_u) if previous_input is None else previous_input
        return np.concatenate(
            [theta, state, np.asarray(reference, dtype=float).ravel(), np.asarray(u_prev, float)]
        )
