"""The MPC's constraints (paper eq. ``mpc``), block by block, with their bounds lbg <= g <= ubg.

In stage order (``nlp_layout``): the initial state, then per stage i < N the dynamics (eq.
``mpc_1``), the tightened obstacle constraints (eq. ``mpc_4``) and, in Cartesian coordinates,
each azimuth's thrust disc and forbidden sector (eqs. ``mpc_2``/``mpc_3`` in those
coordinates), then the obstacle constraints at N. Input boxes and sigma >= 0 (eq. ``mpc_6``) are
variable bounds (``nlp``).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from asv_model.dynamics import cartesian_components
from asv_model.scenario import Scenario
from asv_mpc_controller.mpc_model import PredictionModel
from asv_mpc_controller.nlp_layout import N_STATE


class MpcConstraints:
    """Collects g's blocks and their bounds in the order they are added."""

    def __init__(self, scenario: Scenario, model: PredictionModel) -> None:
        self.scenario = scenario
        self.model = model
        self.g: list[ca.SX] = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []

    def _add(self, g: ca.SX, lower: float, upper: float, count: int) -> None:
        self.g.append(g)
        self.lbg += [lower] * count
        self.ubg += [upper] * count

    def initial_state(self, s_0: ca.SX, s_k: ca.SX) -> None:
        """s_0 = s_k: the prediction starts at the measured state."""
        self._add(s_0 - s_k, 0.0, 0.0, s_0.numel())

    def dynamics(self, s_next: ca.SX, predicted: ca.SX) -> None:
        """s_{i+1} = F_theta(s_i, u_i, theta_a) (eq. ``mpc_1``)."""
        self._add(s_next - predicted, 0.0, 0.0, s_next.numel())

    def obstacle_g(self, position: ca.SX) -> ca.SX:
        """g_n(eta^p) = 1 - ||p - c_n||^2 / (r_n + r_0)^2, every obstacle (eq. ``obs_penalty``)."""
        c = ca.DM(self.scenario.obstacle_centers)
        r = ca.DM(self.scenario.obstacle_radii + self.scenario.vessel_radius)
        d2 = (position[0] - c[:, 0]) ** 2 + (position[1] - c[:, 1]) ** 2
        return 1 - d2 / r**2

    def obstacles(self, position: ca.SX, theta_g: ca.SX, sigma: ca.SX) -> None:
        """g_n(eta_i) + theta_g <= sigma_n,i (eq. ``mpc_4``)."""
        n_obs = len(self.scenario.obstacle_radii)
        self._add(self.obstacle_g(position) + theta_g - sigma, -ca.inf, 0.0, n_obs)

    def thruster_limits(self, u: ca.SX) -> None:
        """Cartesian azimuths: ||f|| <= f_max, and the direction outside the forbidden sector
        (||f|| smoothed by the vessel's sector_epsilon). Polar inputs need none (boxes)."""
        model = self.model
        if not model.cartesian:
            return
        vessel, scale = model.vessel, model.forces.force_scale
        comps = cartesian_components(vessel, u)
        for j in vessel.azimuth_indices:
            t = vessel.thrusters[j]
            fx, fy = comps[j]
            fmax = t.f_max / scale
            self._add(fx**2 + fy**2, -ca.inf, fmax**2, 1)  # ||f|| <= f_max
            # forbidden sector: direction not within (pi - alpha_max) of its centre
            half = math.pi - t.alpha_max
            cx, cy = math.cos(t.forbidden_direction), math.sin(t.forbidden_direction)
            eps = model.forces.sector_epsilon[j] / scale
            self._add(
                cx * fx + cy * fy - math.cos(half) * ca.sqrt(fx**2 + fy**2 + eps**2),
                -ca.inf,
                0.0,
                1,
            )

    def per_stage(self) -> int:
        """Constraints in each stage block i < N."""
        n_az = len(self.model.vessel.azimuth_indices)
        n_obs = len(self.scenario.obstacle_radii)
        return N_STATE + n_obs + (2 * n_az if self.model.cartesian else 0)

    def stacked(self) -> tuple[ca.SX, np.ndarray, np.ndarray]:
        """g and its bounds as the NLP takes them."""
        return (
            ca.vertcat(*self.g),
            np.array(self.lbg, dtype=float),
            np.array(self.ubg, dtype=float),
        )
