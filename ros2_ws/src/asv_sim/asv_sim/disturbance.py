"""Disturbance tau_a of eq. ``con-dyn``: the paper's white noise plus an optional sea state.

Per step, tau_a = bias + current + gauss_markov + white noise (all in the body frame):

- white noise: N(0, variance I), one draw per step (the paper's tau_a);
- bias: a constant generalised force in the body frame, or in NED (a current-like force
  fixed in the earth frame, rotated into the body frame with psi of the step's state);
- current: a force of ``current_force`` newtons fixed in NED whose direction is drawn per
  episode seed, uniformly within ``current_direction +- current_sector`` (rad, NED);
- gauss_markov: a first-order Gauss-Markov force (per NED axis x, y and the yaw moment) with
  stationary std ``gauss_markov_std`` and correlation time ``gauss_markov_time``, discretised
  exactly: x_{k+1} = a x_k + sqrt(1 - a^2) sigma w_k, a = exp(-dt / tau), x_0 drawn from the
  stationary N(0, sigma^2), so the process is stationary from the episode's first step.

The white noise draws from the episode seed's own stream exactly as before the sea state
existed (the default scenario's stream is bit-identical); the current's direction and the
Gauss-Markov process draw from streams of their own derived from the same seed, and only when
they are switched on.
"""

from __future__ import annotations

import math

import numpy as np

from asv_model.scenario import DisturbanceConfig

CURRENT_STREAM = 1  # SeedSequence([seed, stream]): the current's direction
GAUSS_MARKOV_STREAM = 2  # the Gauss-Markov process's draws


def ned_to_body(force: np.ndarray, psi: float) -> np.ndarray:
    """R(psi)^T [fx, fy] with the moment unchanged: a force given in NED in the body frame."""
    c, s = math.cos(psi), math.sin(psi)
    fx, fy, fn = force
    return np.array([c * fx + s * fy, -s * fx + c * fy, fn])


def gauss_markov_coefficient(dt: float, tau: float) -> float:
    """a = exp(-dt / tau) of the exact discretisation of a first-order Gauss-Markov process."""
    return math.exp(-dt / tau)


class Disturbance:
    """Seeded tau_a generator; ``reset(seed)`` restarts the episode (same seed, same draws).

    ``dt`` is the step (s) the Gauss-Markov process advances by per ``sample``; it is needed
    only when that process is on."""

    def __init__(self, config: DisturbanceConfig, seed: int = 0, dt: float | None = None) -> None:
        self.config = config
        self._std = math.sqrt(config.variance)
        self._bias = np.asarray(config.bias, dtype=float)
        self._gm_std = np.asarray(config.gauss_markov_std, dtype=float)
        self._gm_on = bool(np.any(self._gm_std > 0.0))
        if self._gm_on and (dt is None or not dt > 0.0):
            raise ValueError("Disturbance: the Gauss-Markov force needs the step dt > 0")
        self._gm_a = gauss_markov_coefficient(dt, config.gauss_markov_time) if self._gm_on else 0.0
        self._gm_gain = math.sqrt(1.0 - self._gm_a**2) * self._gm_std
        self.current_ned = np.zeros(3)  # this episode's current force in NED (N, N, 0)
        self.current_direction = float(config.current_direction)
        self.gauss_markov = np.zeros(3)  # the Gauss-Markov force of the next step (NED x, y, N)
        self.reset(seed)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        cfg = self.config
        if cfg.current_force > 0.0:
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), CURRENT_STREAM]))
            offset = rng.uniform(-cfg.current_sector, cfg.current_sector)
            self.current_direction = float(cfg.current_direction + offset)
            self.current_ned = cfg.current_force * np.array(
                [math.cos(self.current_direction), math.sin(self.current_direction), 0.0]
            )
        if self._gm_on:
            self._gm_rng = np.random.default_rng(
                np.random.SeedSequence([int(seed), GAUSS_MARKOV_STREAM])
            )
            self.gauss_markov = self._gm_std * self._gm_rng.standard_normal(3)

    def bias_body(self, psi: float) -> np.ndarray:
        """The bias in the body frame: R(psi)^T [bx, by] for NED, unchanged for body."""
        if self.config.bias_frame == "body":
            return self._bias.copy()
        return ned_to_body(self._bias, psi)

    def sample(self, psi: float) -> np.ndarray:
        """One draw of tau_a (body frame) for a step starting at heading psi; advances the
        Gauss-Markov process by one step."""
        noise = self._rng.standard_normal(3)
        tau = self.bias_body(psi) + self._std * noise
        if self.config.current_force > 0.0:
            tau = tau + ned_to_body(self.current_ned, psi)
        if self._gm_on:
            tau = tau + ned_to_body(self.gauss_markov, psi)
            w = self._gm_rng.standard_normal(3)
            self.gauss_markov = self._gm_a * self.gauss_markov + self._gm_gain * w
        return tau


__all__ = ["Disturbance", "gauss_markov_coefficient", "ned_to_body"]
