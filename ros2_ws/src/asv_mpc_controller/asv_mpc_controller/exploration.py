"""Exploration for learning (SPEC section 5): a = pi_theta(s) + e, projected onto the inputs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asv_sim.config_io import require
from asv_sim.vessel import VesselConfig


@dataclass(frozen=True)
class ExplorationConfig:
    enabled: bool = False  # off outside learning
    std_fraction: float = 0.05  # std of e as a fraction of each input's range
    decay: float = 1.0  # std multiplied by decay**episode_index
    seed: int = 0

    def __post_init__(self) -> None:
        require(self.std_fraction >= 0.0, "exploration.std_fraction", "must be >= 0")
        require(0.0 < self.decay <= 1.0, "exploration.decay", "must be in (0, 1]")


def input_ranges(vessel: VesselConfig, coordinates: str) -> np.ndarray:
    """Width of each action coordinate's range (N or rad)."""
    out: list[float] = []
    for t in vessel.thrusters:
        if coordinates == "cartesian":
            out += [t.f_max - t.f_min] if t.kind == "tunnel" else [2 * t.f_max, 2 * t.f_max]
        else:
            out.append(t.f_max - t.f_min)
    if coordinates == "polar":
        out += [2 * vessel.thrusters[i].alpha_max for i in vessel.azimuth_indices]
    return np.array(out)


def project_action(vessel: VesselConfig, coordinates: str, a: np.ndarray) -> np.ndarray:
    """Nearest admissible action: force bounds, azimuth disc and forbidden sector (Cartesian),
    or the force and angle boxes (polar)."""
    a = np.array(a, dtype=float)
    if coordinates == "polar":
        n = vessel.n_thrusters
        a[:n] = np.clip(a[:n], vessel.f_min, vessel.f_max)
        for k, i in enumerate(vessel.azimuth_indices):
            lo, hi = vessel.thrusters[i].alpha_bounds
            a[n + k] = np.clip(a[n + k], lo, hi)
        return a
    k = 0
    for t in vessel.thrusters:
        if t.kind == "tunnel":
            a[k] = np.clip(a[k], t.f_min, t.f_max)
            k += 1
            continue
        fx, fy = a[k], a[k + 1]
        mag = math.hypot(fx, fy)
        if mag > t.f_max:
            fx, fy = fx * t.f_max / mag, fy * t.f_max / mag
            mag = t.f_max
        if mag > 0.0:
            rel = math.remainder(math.atan2(fy, fx) - t.alpha, 2 * math.pi)
            if abs(rel) > t.alpha_max:  # inside the forbidden sector: rotate to its edge
                ang = t.alpha + math.copysign(t.alpha_max, rel)
                fx, fy = mag * math.cos(ang), mag * math.sin(ang)
        a[k], a[k + 1] = fx, fy
        k += 2
    return a


class Exploration:
    """Seeded Gaussian exploration noise with optional per-episode decay."""

    def __init__(self, vessel: VesselConfig, coordinates: str, config: ExplorationConfig) -> None:
        self.vessel, self.coordinates, self.config = vessel, coordinates, config
        self._ranges = input_ranges(vessel, coordinates)
        self._rng = np.random.default_rng(config.seed)
        self._episode_index = 0

    def start_episode(self, episode_index: int, seed: int | None = None) -> None:
        self._episode_index = episode_index
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    @property
    def std(self) -> np.ndarray:
        c = self.config
        return c.std_fraction * c.decay**self._episode_index * self._ranges

    def apply(self, policy_action: np.ndarray) -> np.ndarray:
        if not self.config.enabled:
            return np.array(policy_action, dtype=float)
        noisy = policy_action + self._rng.normal(0.0, 1.0, policy_action.size) * self.std
        return project_action(self.vessel, self.coordinates, noisy)
