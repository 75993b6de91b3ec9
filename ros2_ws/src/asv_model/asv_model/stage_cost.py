"""RL stage cost L(s_k, a_k) of eq. ``rl cost`` (docs/design.md §3), evaluated on numbers.

Path mode (||eta - eta_d||^2 > d):   L = l + O + xi
Docking mode (||eta - eta_d||^2 <= d): L = h (- d if continuous_switch) + Gamma + xi
with l = ||p - P^ref_k||^2, O of eq. ``safe``, Gamma of eq. ``docking_penalty`` and xi the
singular-configuration penalty (built once from ``dynamics.singularity_penalty_from_matrix``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import IntEnum

import casadi as ca
import numpy as np

from asv_model.dynamics import singularity_penalty_from_matrix, thruster_matrix
from asv_model.scenario import Scenario
from asv_model.vessel import VesselConfig


class Mode(IntEnum):
    """Mode of a state; values match asv_msgs/VesselState MODE_* constants."""

    PATH_FOLLOWING = 0
    DOCKING = 1


@dataclass(frozen=True)
class StageCostBreakdown:
    """Every term of L. Terms of the inactive mode are 0, so ``total`` is the sum of all."""

    mode: Mode
    path_error: float = 0.0  # l
    obstacle: float = 0.0  # O
    docking: float = 0.0  # h
    switch_offset: float = 0.0  # -d when continuous_switch, else 0
    region: float = 0.0  # Gamma
    singularity: float = 0.0  # xi
    terminal: float = 0.0  # truncation cost (added by the simulator at the step cap)

    @property
    def total(self) -> float:
        return (
            self.path_error
            + self.obstacle
            + self.docking
            + self.switch_offset
            + self.region
            + self.singularity
            + self.terminal
        )

    def with_terminal(self, cost: float) -> StageCostBreakdown:
        return dataclasses.replace(self, terminal=float(cost))


def singularity_function(
    vessel: VesselConfig, rho: float, epsilon: float, weights: tuple[float, ...]
) -> ca.Function:
    """xi(alpha) as a CasADi Function (the formula lives in dynamics.py only)."""
    alpha = ca.SX.sym("alpha", vessel.n_thrusters)
    xi = singularity_penalty_from_matrix(thruster_matrix(vessel, alpha), rho, epsilon, weights)
    return ca.Function("xi", [alpha], [xi], ["alpha"], ["xi"])


class StageCost:
    """L of eq. ``rl cost`` for one vessel and scenario."""

    def __init__(self, vessel: VesselConfig, scenario: Scenario) -> None:
        cfg = scenario.config.stage_cost
        self.config = cfg
        self.scenario = scenario
        self.switch_distance = scenario.config.switch_distance
        self._weights = np.asarray(cfg.obstacle_weights, dtype=float)
        self._xi = singularity_function(
            vessel, cfg.singularity_rho, cfg.singularity_epsilon, cfg.singularity_weights
        )
        if cfg.force_units == "normalised":
            scale = np.maximum(np.abs(vessel.f_min), np.abs(vessel.f_max))
            self._force_scale = np.where(scale > 0.0, scale, 1.0)
        else:
            self._force_scale = np.ones(vessel.n_thrusters)

    def mode(self, state: np.ndarray) -> Mode:
        """Docking iff ||eta - eta_d||^2 <= d (wrapped heading); takes eta or s."""
        eta = np.asarray(state, dtype=float)[:3]
        return Mode.DOCKING if self.scenario.is_docking(eta) else Mode.PATH_FOLLOWING

    def singularity(self, alpha: np.ndarray) -> float:
        return float(self._xi(np.asarray(alpha, dtype=float)))

    def path_error(self, position: np.ndarray, reference: np.ndarray) -> float:
        """l = ||p - P^ref_k||^2."""
        diff = np.asarray(position, dtype=float)[:2] - np.asarray(reference, dtype=float)
        return float(diff @ diff)

    def obstacle(self, position: np.ndarray) -> float:
        """O = sum_n c_n max(0, g_n + d_s) (eq. safe)."""
        g = self.scenario.obstacle_constraints(position)
        return float(self._weights @ np.maximum(0.0, g + self.config.safe_distance))

    def region(self, position: np.ndarray) -> float:
        """Gamma = kappa (1 - 1_S(p)) (eq. docking_penalty)."""
        inside = self.scenario.in_safe_region(position)
        return 0.0 if inside else float(self.config.region_penalty)

    def docking(self, eta: np.ndarray, nu: np.ndarray, force: np.ndarray) -> float:
        """h = ||eta - eta_d||^2 + ||nu||^2 + ||f / f_scale||^2 (f_scale = f_max or 1 N)."""
        nu = np.asarray(nu, dtype=float)
        f = np.asarray(force, dtype=float) / self._force_scale
        return self.scenario.dock_distance_sq(eta) + float(nu @ nu) + float(f @ f)

    def __call__(
        self, state: np.ndarray, force: np.ndarray, alpha: np.ndarray, reference: np.ndarray
    ) -> StageCostBreakdown:
        """L(s_k, a_k) with P^ref_k = ``reference``; the mode is that of s_k."""
        s = np.asarray(state, dtype=float)
        eta, nu = s[:3], s[3:6]
        xi = self.singularity(alpha)
        mode = self.mode(eta)
        if mode is Mode.PATH_FOLLOWING:
            return StageCostBreakdown(
                mode=mode,
                path_error=self.path_error(eta, reference),
                obstacle=self.obstacle(eta),
                singularity=xi,
            )
        offset = -self.switch_distance if self.config.continuous_switch else 0.0
        return StageCostBreakdown(
            mode=mode,
            docking=self.docking(eta, nu, force),
            switch_offset=offset,
            region=self.region(eta),
            singularity=xi,
        )


__all__ = ["Mode", "StageCost", "StageCostBreakdown", "singularity_function"]
