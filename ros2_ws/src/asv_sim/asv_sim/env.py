"""Gymnasium-style environment over ``Simulator`` (duck-typed: no gymnasium dependency).

reset(seed, options) -> (obs, info); step(a) -> (obs, reward = -L, terminated, truncated, info).
Observation s = [x, y, psi, u, v, r]; action a = [f (n), alpha (n)], or with
``reduced_action`` [f (n), alpha of the azimuths] (5 numbers for the default vessel).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from asv_sim.scenario import ScenarioConfig, load_scenario_config
from asv_sim.sim_config import SimulatorConfig
from asv_sim.simulator import Simulator
from asv_sim.vessel import VesselConfig, load_vessel

OBSERVATION_NAMES = ("x", "y", "psi", "u", "v", "r")
OBSERVATION_UNITS = ("m", "m", "rad", "m/s", "m/s", "rad/s")


@dataclass(frozen=True)
class Box:
    """Minimal stand-in for gymnasium.spaces.Box (low, high, shape, dtype, contains, sample)."""

    low: np.ndarray
    high: np.ndarray

    @property
    def shape(self) -> tuple[int, ...]:
        return self.low.shape

    @property
    def dtype(self) -> np.dtype:
        return self.low.dtype

    def contains(self, x: Any) -> bool:
        x = np.asarray(x, dtype=float)
        return x.shape == self.shape and bool(np.all((x >= self.low) & (x <= self.high)))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        low = np.where(np.isfinite(self.low), self.low, -1.0)
        high = np.where(np.isfinite(self.high), self.high, 1.0)
        return rng.uniform(low, high)


class AsvEnv:
    """The freight mission as an RL environment; the reward is -L (eq. ``rl cost``)."""

    def __init__(
        self,
        vessel: VesselConfig | None = None,
        scenario_config: ScenarioConfig | None = None,
        sim_config: SimulatorConfig | None = None,
        reduced_action: bool = False,
    ) -> None:
        vessel = vessel if vessel is not None else load_vessel()
        scenario_config = scenario_config if scenario_config is not None else load_scenario_config()
        self.sim = Simulator(vessel, scenario_config, sim_config)
        self.vessel = vessel
        self.reduced_action = reduced_action
        self._angle_index = np.array(
            vessel.azimuth_indices if reduced_action else range(vessel.n_thrusters), int
        )
        low = np.concatenate([vessel.f_min, vessel.alpha_min[self._angle_index]])
        high = np.concatenate([vessel.f_max, vessel.alpha_max[self._angle_index]])
        self.action_space = Box(low, high)
        self.observation_space = Box(np.full(6, -np.inf), np.full(6, np.inf))
        self.observation = {"names": OBSERVATION_NAMES, "units": OBSERVATION_UNITS}

    @property
    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.action_space.low.copy(), self.action_space.high.copy()

    def split_action(self, action: Any) -> tuple[np.ndarray, np.ndarray]:
        """(f, alpha) of an action; dropped fixed angles take their fixed values."""
        a = np.asarray(action, dtype=float).reshape(-1)
        n = self.vessel.n_thrusters
        if a.shape != self.action_space.shape:
            raise ValueError(f"action needs {self.action_space.shape[0]} numbers, got {a.size}")
        alpha = np.array([t.alpha for t in self.vessel.thrusters])
        alpha[self._angle_index] = a[n:]
        return a[:n], alpha

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """options: ``eta0``, ``nu0`` (default: the scenario start A)."""
        options = options or {}
        state = self.sim.reset(seed=seed, eta0=options.get("eta0"), nu0=options.get("nu0"))
        info = {
            "episode": state.episode,
            "step": 0,
            "projection": state.projection,
            "mode": state.mode,
            "seed": self.sim.seed,
        }
        return np.array(state.s), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        force, alpha = self.split_action(action)
        result = self.sim.step(force, alpha)
        info = dict(result.info)
        info.update(
            stage_cost=result.stage_cost,
            breakdown=result.breakdown,
            mode=result.mode,
            clipped=result.clipped,
            rejected=result.rejected,
            applied_force=result.applied_force,
            applied_alpha=result.applied_alpha,
        )
        return (
            np.array(result.state.s),
            -result.stage_cost,
            result.terminated,
            result.truncated,
            info,
        )


__all__ = ["AsvEnv", "Box", "OBSERVATION_NAMES", "OBSERVATION_UNITS"]
