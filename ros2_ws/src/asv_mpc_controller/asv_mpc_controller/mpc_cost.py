"""The MPC cost Omega_theta (paper eq. ``mpc_cost``), term by term.

    Omega_theta = theta_d / (||eta - eta_d||^2 + delta) * (h_theta(eta_N, nu_N)
                                                            + Gamma_theta(eta_N))
                  + omega_f' sigma_N
                  + sum_i [ l_theta(eta_i) + xi(alpha_i) + omega' sigma_i ]  (+ two optional
                  input terms of this implementation, 0 = the paper's cost)

with l_theta, h_theta and Gamma_theta of eq. ``approx``. theta's entries arrive as the NLP
parameter's slices by name (``asv_mpc_controller.theta.THETA``). Choices the paper leaves open
(docs/design.md): the heading error enters as 2 (1 - cos dpsi); the docking-region indicator of
Gamma_theta is the smooth sum of squared violations of S's half-planes; the denominator uses the
measured pose by default (``terminal_denominator``).
"""

from __future__ import annotations

import casadi as ca

from asv_model.dynamics import singularity_penalty_from_matrix
from asv_model.scenario import Scenario
from asv_mpc_controller.mpc_config import MpcConfig
from asv_mpc_controller.mpc_model import PredictionModel

Theta = dict[str, ca.SX]


class MpcCost:
    """The cost terms of one MPC formulation (scenario, weights and options fixed)."""

    def __init__(self, scenario: Scenario, config: MpcConfig, model: PredictionModel) -> None:
        self.scenario = scenario
        self.config = config
        self.model = model
        self.stage_cost_config = scenario.config.stage_cost
        self.dock = ca.DM(scenario.dock_pose)
        self.omega = ca.DM(config.slack_weights)
        self.omega_f = ca.DM(config.terminal_slack_weights)

    # --- stage i < N ------------------------------------------------------------------------
    def path_following(self, theta: Theta, position: ca.SX, reference: ca.SX) -> ca.SX:
        """l_theta = ||eta^p_i - P^ref_i||^2 with Theta_l = diag(theta_l)^2 (eq. ``approx``)."""
        theta_l_sq = theta["theta_l"] ** 2
        d_ref = position - reference
        return theta_l_sq[0] * d_ref[0] ** 2 + theta_l_sq[1] * d_ref[1] ** 2

    def singularity_penalty(self, thruster_matrix: ca.SX) -> ca.SX:
        """xi(alpha_i): the singular-configuration penalty of T(alpha) (eq. ``mpc_cost``)."""
        c = self.stage_cost_config
        return singularity_penalty_from_matrix(
            thruster_matrix, c.singularity_rho, c.singularity_epsilon, c.singularity_weights
        )

    def input_regularization(self, u: ca.SX) -> ca.SX:
        """input_regularization * sum ||f / f_max||^2 (not in the paper; docs/design.md §4)."""
        return self.config.input_regularization * ca.sumsqr(u * self.model.input_normaliser())

    def input_rate_regularization(self, u: ca.SX, u_before: ca.SX) -> ca.SX:
        """input_rate_regularization * sum ||(u_i - u_(i-1)) / f_max||^2 (not in the paper)."""
        return self.config.input_rate_regularization * ca.sumsqr(
            (u - u_before) * self.model.input_normaliser()
        )

    def stage_terms(
        self,
        theta: Theta,
        state: ca.SX,
        u: ca.SX,
        u_before: ca.SX,
        sigma: ca.SX,
        reference: ca.SX,
        thruster_matrix: ca.SX,
    ) -> list[ca.SX]:
        """The terms of stage i, in the order they are summed: l_theta, xi + omega' sigma_i,
        then the optional input terms where their weights are > 0."""
        terms = [
            self.path_following(theta, state[:2], reference),
            self.singularity_penalty(thruster_matrix) + ca.dot(self.omega, sigma),
        ]
        if self.config.input_regularization > 0.0:
            terms.append(self.input_regularization(u))
        if self.config.input_rate_regularization > 0.0:
            terms.append(self.input_rate_regularization(u, u_before))
        return terms

    # --- terminal stage N -------------------------------------------------------------------
    def pose_error_sq(self, eta: ca.SX, weights_sq: ca.SX) -> ca.SX:
        """||eta - eta_d||^2_W with 2(1 - cos dpsi) for dpsi^2 (docs/design.md §2)."""
        e = eta - self.dock
        return (
            weights_sq[0] * e[0] ** 2
            + weights_sq[1] * e[1] ** 2
            + weights_sq[2] * 2 * (1 - ca.cos(e[2]))
        )

    def terminal_cost(self, theta: Theta, s_n: ca.SX, s_k: ca.SX) -> ca.SX:
        """h_theta + Gamma_theta (eq. ``approx``) weighted by theta_d / (||e||^2 + delta)."""
        denominator_eta = s_k[:3] if self.config.terminal_denominator == "measured" else s_n[:3]
        weight = theta["theta_d"] / (
            self.pose_error_sq(denominator_eta, ca.DM.ones(3)) + self.config.delta
        )
        h_theta = self.pose_error_sq(s_n[:3], theta["theta_eta"] ** 2) + ca.dot(
            theta["theta_nu"] ** 2, s_n[3:6] ** 2
        )
        return weight * (h_theta + self.docking_region_penalty(theta, s_n[:2]))

    def docking_region_penalty(self, theta: Theta, position: ca.SX) -> ca.SX:
        """Gamma_theta = theta_kappa sum max(0, A_S p - b_S)^2: a smooth 1 - 1_S (eq. approx)."""
        a_s = ca.DM(self.scenario.safe_region_a)
        b_s = ca.DM(self.scenario.safe_region_b)
        return theta["theta_kappa"] * ca.sumsqr(ca.fmax(0, ca.mtimes(a_s, position) - b_s))

    def terminal_terms(self, theta: Theta, s_n: ca.SX, sigma_n: ca.SX, s_k: ca.SX) -> ca.SX:
        """Omega_theta's terminal part: the weighted h_theta + Gamma_theta, + omega_f' sigma_N."""
        return self.terminal_cost(theta, s_n, s_k) + ca.dot(self.omega_f, sigma_n)
