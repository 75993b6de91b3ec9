"""Disturbance tau_a of eq. ``con-dyn``: tau_a ~ N(bias, variance I), one draw per step.

The bias is a constant generalised force given in the body frame, or in NED (a current-like
force fixed in the earth frame, rotated into the body frame with psi of the step's state).
"""

from __future__ import annotations

import math

import numpy as np

from asv_sim.scenario import DisturbanceConfig


class Disturbance:
    """Seeded tau_a generator; ``reset(seed)`` restarts the stream (same seed, same draws)."""

    def __init__(self, config: DisturbanceConfig, seed: int = 0) -> None:
        self.config = config
        self._std = math.sqrt(config.variance)
        self._bias = np.asarray(config.bias, dtype=float)
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def bias_body(self, psi: float) -> np.ndarray:
        """The bias in the body frame: R(psi)^T [bx, by] for NED, unchanged for body."""
        if self.config.bias_frame == "body":
            return self._bias.copy()
        c, s = math.cos(psi), math.sin(psi)
        bx, by, bn = self._bias
        return np.array([c * bx + s * by, -s * bx + c * by, bn])

    def sample(self, psi: float) -> np.ndarray:
        """One draw of tau_a (body frame) for a step starting at heading psi."""
        noise = self._rng.standard_normal(3)
        return self.bias_body(psi) + self._std * noise


__all__ = ["Disturbance"]
