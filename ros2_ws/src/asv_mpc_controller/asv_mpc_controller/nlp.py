"""The parametrised MPC of paper eqs. ``mpc``/``approx`` as one CasADi SX NLP, built once.

Decision variables in stage order w = (s_0, u_0, sigma_0, s_1, u_1, sigma_1, ..., s_N, sigma_N);
NLP parameters p = (theta, s_k, P^ref_0..N-1, u_prev): changing theta never rebuilds anything
(u_prev, the input applied at the previous step, enters only the optional input-rate term).
Constraints g in stage blocks: [s_0 - s_k], then per stage i < N [dynamics, obstacles, (disc,
sector)], then [obstacles at N] -- so a solution shifts by whole blocks for warm starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from asv_mpc_controller.mpc_config import MpcConfig, force_constants
from asv_mpc_controller.theta import THETA
from asv_sim.dynamics import (
    cartesian_components,
    cartesian_dim,
    rk4,
    singularity_penalty_from_matrix,
    thrust_cartesian,
    thrust_polar,
    thruster_matrix,
    thruster_matrix_from_directions,
)
from asv_sim.scenario import Scenario, StageCostConfig
from asv_sim.vessel import VesselConfig

N_STATE = 6


@dataclass(frozen=True)
class NlpLayout:
    """Index bookkeeping of w, g and p."""

    horizon: int
    n_u: int
    n_sigma: int
    n_stage_g: int  # constraints per stage block i < N
    n_theta: int

    @property
    def stage_w(self) -> int:
        return N_STATE + self.n_u + self.n_sigma

    @property
    def n_w(self) -> int:
        return self.horizon * self.stage_w + N_STATE + self.n_sigma

    @property
    def n_g(self) -> int:
        return N_STATE + self.horizon * self.n_stage_g + self.n_sigma

    def state(self, i: int) -> slice:
        k = i * self.stage_w
        return slice(k, k + N_STATE)

    def control(self, i: int) -> slice:
        k = i * self.stage_w + N_STATE
        return slice(k, k + self.n_u)

    def sigma(self, i: int) -> slice:
        k = i * self.stage_w + N_STATE + (self.n_u if i < self.horizon else 0)
        return slice(k, k + self.n_sigma)

    @property
    def p_theta(self) -> slice:
        return slice(0, self.n_theta)

    @property
    def p_state(self) -> slice:
        return slice(self.n_theta, self.n_theta + N_STATE)

    @property
    def p_reference(self) -> slice:
        k = self.n_theta + N_STATE
        return slice(k, k + 2 * self.horizon)

    @property
    def p_previous_input(self) -> slice:
        k = self.n_theta + N_STATE + 2 * self.horizon
        return slice(k, k + self.n_u)

    @property
    def n_p(self) -> int:
        return self.n_theta + N_STATE + 2 * self.horizon + self.n_u


class MpcNlp:
    """Symbolic NLP + bounds; `solver` is an IPOPT nlpsol on the expanded SX graph."""

    def __init__(self, vessel: VesselConfig, scenario: Scenario, config: MpcConfig) -> None:
        self.vessel = vessel
        self.scenario = scenario
        self.config = config
        self.forces = force_constants(config, vessel)  # the config's fractions, in N
        n = config.horizon
        cartesian = config.action_coordinates == "cartesian"
        n_u = (
            cartesian_dim(vessel)
            if cartesian
            else len(vessel.tunnel_indices) + 2 * len(vessel.azimuth_indices)
        )
        n_obs = len(scenario.obstacle_radii)
        n_az = len(vessel.azimuth_indices)
        n_stage_g = N_STATE + n_obs + (2 * n_az if cartesian else 0)
        self.layout = NlpLayout(n, n_u, n_obs, n_stage_g, THETA.size)
        lay = self.layout

        w = ca.SX.sym("w", lay.n_w)
        p = ca.SX.sym("p", lay.n_p)
        th = {name: p[lay.p_theta][sl] for name, sl in THETA.slices().items()}
        s_k = p[lay.p_state]
        p_ref = ca.reshape(p[lay.p_reference], 2, n)
        u_prev = p[lay.p_previous_input]

        dt = scenario.config.dt
        scale = self.forces.force_scale
        dock = ca.DM(scenario.dock_pose)
        cost_cfg: StageCostConfig = scenario.config.stage_cost
        omega = ca.DM(config.slack_weights)
        omega_f = ca.DM(config.terminal_slack_weights)

        def obstacle_g(eta: ca.SX) -> ca.SX:
            c = ca.DM(scenario.obstacle_centers)
            r = ca.DM(scenario.obstacle_radii + scenario.vessel_radius)
            d2 = (eta[0] - c[:, 0]) ** 2 + (eta[1] - c[:, 1]) ** 2
            return 1 - d2 / r**2  # g_n (eq. obs_penalty)

        def tau_of(u: ca.SX) -> tuple[ca.SX, ca.SX]:
            """Generalised force and the singular-configuration penalty xi of stage input u."""
            if cartesian:
                comps = cartesian_components(vessel, u * scale)
                cos_a, sin_a = [], []
                for j, (t, (fx, fy)) in enumerate(zip(vessel.thrusters, comps, strict=False)):
                    if t.kind == "tunnel":
                        cos_a.append(math.cos(t.alpha))
                        sin_a.append(math.sin(t.alpha))
                    else:
                        eps = self.forces.direction_epsilon[j]
                        norm = ca.sqrt(fx**2 + fy**2 + eps**2)
                        cos_a.append(fx / norm)
                        sin_a.append(fy / norm)
                thr = thruster_matrix_from_directions(
                    vessel, ca.vertcat(*cos_a), ca.vertcat(*sin_a)
                )
                return thrust_cartesian(vessel, u * scale), singularity_penalty_from_matrix(
                    thr,
                    cost_cfg.singularity_rho,
                    cost_cfg.singularity_epsilon,
                    cost_cfg.singularity_weights,
                )
            force, alpha = self._polar_split(u)
            return thrust_polar(vessel, force * scale, alpha), singularity_penalty_from_matrix(
                thruster_matrix(vessel, alpha),
                cost_cfg.singularity_rho,
                cost_cfg.singularity_epsilon,
                cost_cfg.singularity_weights,
            )

        def pose_error_sq(eta: ca.SX, weights_sq: ca.SX) -> ca.SX:
            """||eta - eta_d||^2_W with 2(1 - cos dpsi) for dpsi^2 (docs/design.md §2)."""
            e = eta - dock
            return (
                weights_sq[0] * e[0] ** 2
                + weights_sq[1] * e[1] ** 2
                + weights_sq[2] * 2 * (1 - ca.cos(e[2]))
            )

        g_list: list[ca.SX] = [w[lay.state(0)] - s_k]
        lbg: list[float] = [0.0] * N_STATE
        ubg: list[float] = [0.0] * N_STATE
        cost = 0
        for i in range(n):
            s_i = w[lay.state(i)]
            u_i = w[lay.control(i)]
            sig_i = w[lay.sigma(i)]
            tau, xi = tau_of(u_i)
            s_next = rk4(vessel, s_i, tau + th["theta_a"], dt, 1)  # F_theta (eq. mpc_1)
            g_list.append(w[lay.state(i + 1)] - s_next)
            lbg += [0.0] * N_STATE
            ubg += [0.0] * N_STATE
            g_list.append(obstacle_g(s_i[:2]) + th["theta_g"] - sig_i)  # eq. mpc_4
            lbg += [-ca.inf] * n_obs
            ubg += [0.0] * n_obs
            if cartesian:
                comps = cartesian_components(vessel, u_i)
                for j in vessel.azimuth_indices:
                    t = vessel.thrusters[j]
                    fx, fy = comps[j]
                    fmax = t.f_max / scale
                    g_list.append(fx**2 + fy**2)  # ||f|| <= f_max
                    lbg.append(-ca.inf)
                    ubg.append(fmax**2)
                    # forbidden sector: direction not within (pi - alpha_max) of its centre
                    half = math.pi - t.alpha_max
                    cx, cy = math.cos(t.forbidden_direction), math.sin(t.forbidden_direction)
                    eps = self.forces.sector_epsilon[j] / scale
                    g_list.append(
                        cx * fx + cy * fy - math.cos(half) * ca.sqrt(fx**2 + fy**2 + eps**2)
                    )
                    lbg.append(-ca.inf)
                    ubg.append(0.0)
            theta_l_sq = th["theta_l"] ** 2
            d_ref = s_i[:2] - p_ref[:, i]
            cost += theta_l_sq[0] * d_ref[0] ** 2 + theta_l_sq[1] * d_ref[1] ** 2  # l_theta
            cost += xi + ca.dot(omega, sig_i)
            if config.input_regularization > 0.0:
                cost += config.input_regularization * ca.sumsqr(u_i * self._input_normaliser())
            if config.input_rate_regularization > 0.0:
                u_before = u_prev if i == 0 else w[lay.control(i - 1)]
                cost += config.input_rate_regularization * ca.sumsqr(
                    (u_i - u_before) * self._input_normaliser()
                )
        s_n = w[lay.state(n)]
        sig_n = w[lay.sigma(n)]
        g_list.append(obstacle_g(s_n[:2]) + th["theta_g"] - sig_n)
        lbg += [-ca.inf] * n_obs
        ubg += [0.0] * n_obs

        # terminal cost: theta_d / (||e||^2 + delta) * (h_theta + Gamma_theta) (eq. mpc_cost)
        ones = ca.DM.ones(3)
        denom_eta = s_k[:3] if config.terminal_denominator == "measured" else s_n[:3]
        weight = th["theta_d"] / (pose_error_sq(denom_eta, ones) + config.delta)
        h_theta = pose_error_sq(s_n[:3], th["theta_eta"] ** 2) + ca.dot(
            th["theta_nu"] ** 2, s_n[3:6] ** 2
        )
        a_s = ca.DM(scenario.safe_region_a)
        b_s = ca.DM(scenario.safe_region_b)
        gamma_theta = th["theta_kappa"] * ca.sumsqr(ca.fmax(0, ca.mtimes(a_s, s_n[:2]) - b_s))
        cost += weight * (h_theta + gamma_theta) + ca.dot(omega_f, sig_n)

        self.w, self.p, self.f = w, p, cost
        self.g = ca.vertcat(*g_list)
        self.lbg = np.array(lbg, dtype=float)
        self.ubg = np.array(ubg, dtype=float)
        assert self.g.numel() == lay.n_g, (self.g.numel(), lay.n_g)
        self.lbw, self.ubw = self._variable_bounds()

    # ------------------------------------------------------------------------------------
    def _polar_split(self, u: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Polar u = [f (all thrusters), alpha (azimuths)] -> full f and alpha vectors."""
        v = self.vessel
        n_thr = v.n_thrusters
        force = u[:n_thr]
        alphas = []
        k = n_thr
        for t in v.thrusters:
            if t.kind == "tunnel":
                alphas.append(ca.SX(t.alpha))
            else:
                alphas.append(u[k])
                k += 1
        return force, ca.vertcat(*alphas)

    def _input_normaliser(self) -> ca.DM:
        """Per-input factor that maps scaled forces to f / f_max (angles: 0)."""
        v, c, scale = self.vessel, self.config, self.forces.force_scale
        out = []
        for t in v.thrusters:
            k = 1 if (t.kind == "tunnel" or c.action_coordinates == "polar") else 2
            out += [scale / t.f_max] * k
        if c.action_coordinates == "polar":
            out += [0.0] * len(v.azimuth_indices)
        return ca.DM(out)

    def _control_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        v, c, scale = self.vessel, self.config, self.forces.force_scale
        lo, hi = [], []
        if c.action_coordinates == "cartesian":
            for t in v.thrusters:
                if t.kind == "tunnel":
                    lo.append(t.f_min / scale)
                    hi.append(t.f_max / scale)
                else:
                    b = c.box_factor * t.f_max / scale
                    lo += [-b, -b]
                    hi += [b, b]
        else:
            lo = [t.f_min / scale for t in v.thrusters]
            hi = [t.f_max / scale for t in v.thrusters]
            for t in v.thrusters:
                if t.kind == "azimuth":
                    lo.append(t.alpha_bounds[0])
                    hi.append(t.alpha_bounds[1])
        return np.array(lo), np.array(hi)

    def _variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lay = self.layout
        lbw = np.full(lay.n_w, -np.inf)
        ubw = np.full(lay.n_w, np.inf)
        u_lo, u_hi = self._control_bounds()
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
