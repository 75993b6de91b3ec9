"""The MPC's prediction model F_theta (paper eq. ``mpc_1``) and its inputs, symbolically.

The decision input u of a stage is the thrust in scaled units (f / force_scale): Cartesian
(default) body-frame components, one per tunnel and (f_x, f_y) per azimuth, or the paper's
polar (f, alpha). This module maps u to the generalised force tau = T(alpha) f, steps the shared
dynamics (``asv_model.dynamics``) with tau + theta_a, and gives u's bounds and its f / f_max
normaliser. The cost (``mpc_cost``) and the constraints (``mpc_constraints``) use it.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from asv_model.dynamics import (
    cartesian_components,
    cartesian_dim,
    rk4,
    thrust_cartesian,
    thrust_polar,
    thruster_matrix,
    thruster_matrix_from_directions,
)
from asv_model.vessel import VesselConfig
from asv_mpc_controller.mpc_config import ForceConstants, MpcConfig


class PredictionModel:
    """u -> (tau, T) and s_{i+1} = F_theta(s_i, u_i, theta_a) for one vessel and formulation."""

    def __init__(
        self, vessel: VesselConfig, config: MpcConfig, forces: ForceConstants, dt: float
    ) -> None:
        self.vessel = vessel
        self.config = config
        self.forces = forces
        self.dt = dt
        self.cartesian = config.action_coordinates == "cartesian"

    @property
    def n_u(self) -> int:
        """Inputs per stage."""
        v = self.vessel
        if self.cartesian:
            return cartesian_dim(v)
        return len(v.tunnel_indices) + 2 * len(v.azimuth_indices)

    def actuation(self, u: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Generalised force tau and the thruster matrix T (eq. ``T(alpha)``) of input u.

        Cartesian: T's azimuth columns use the direction f / sqrt(||f||^2 + eps^2), smooth at
        zero thrust (eps = the vessel's direction_epsilon)."""
        vessel, scale = self.vessel, self.forces.force_scale
        if self.cartesian:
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
            matrix = thruster_matrix_from_directions(vessel, ca.vertcat(*cos_a), ca.vertcat(*sin_a))
            return thrust_cartesian(vessel, u * scale), matrix
        force, alpha = self.polar_split(u)
        return thrust_polar(vessel, force * scale, alpha), thruster_matrix(vessel, alpha)

    def next_state(self, state: ca.SX, tau: ca.SX, theta_a: ca.SX) -> ca.SX:
        """F_theta (eq. ``mpc_1``): one RK4 step of the dynamics under tau + theta_a."""
        return rk4(self.vessel, state, tau + theta_a, self.dt, 1)

    def polar_split(self, u: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Polar u = [f (all thrusters), alpha (azimuths)] -> full f and alpha vectors."""
        v = self.vessel
        force = u[: v.n_thrusters]
        alphas = []
        k = v.n_thrusters
        for t in v.thrusters:
            if t.kind == "tunnel":
                alphas.append(ca.SX(t.alpha))
            else:
                alphas.append(u[k])
                k += 1
        return force, ca.vertcat(*alphas)

    def input_normaliser(self) -> ca.DM:
        """Per-input factor that maps scaled forces to f / f_max (angles: 0)."""
        v, scale = self.vessel, self.forces.force_scale
        out = []
        for t in v.thrusters:
            k = 1 if (t.kind == "tunnel" or not self.cartesian) else 2
            out += [scale / t.f_max] * k
        if not self.cartesian:
            out += [0.0] * len(v.azimuth_indices)
        return ca.DM(out)

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box on u (eqs. ``mpc_2``, ``mpc_3``; Cartesian: a box around the disc)."""
        v, c, scale = self.vessel, self.config, self.forces.force_scale
        lo, hi = [], []
        if self.cartesian:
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
