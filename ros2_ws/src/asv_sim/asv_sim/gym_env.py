"""The freight mission as a Gymnasium environment, registered as ``AsvFreight-v0``.

    import gymnasium
    env = gymnasium.make("asv_sim.gym_env:AsvFreight-v0", scenario_file="my_scenario.yaml")

(the ``module:`` prefix imports this module, which registers the id; after ``import
asv_sim.gym_env`` plain ``"AsvFreight-v0"`` works too). It is the ``Simulator`` core, the
plant of the ROS simulator node, with nothing else:

- observation s_k = [x, y, psi, u, v, r] (NED position, heading in (-pi, pi], FRD velocities);
- action a_k = the MPC's action in its polar coordinates (``MpcSolver.polar_to_action``): the
  forces f (one per thruster, N) then the angles alpha of the azimuth thrusters (rad; a
  tunnel's angle is fixed, it is no action), within the vessel's bounds [f_min, f_max] and
  ``alpha_bounds``: what the controller commands (``ThrusterCommand`` carries the fixed angles
  as well; ``action_of`` maps a command to the action). The simulator applies it as the node
  does: clipped into the bounds, a non-finite one rejected (zero thrust), both in ``info``;
- reward = -L(s_k, a_k), the RL stage cost (its truncation cost included on the step that hits
  the step cap), so the return is -J;
- terminated: docked (the scenario's docking test on s_{k+1}); truncated: the scenario's
  ``step_cap`` reached without docking (``info["failed"]``);
- seeds are the simulator's: ``reset(seed=n)`` runs the episode of disturbance seed n (and its
  start pose, where the scenario spreads it), exactly as ``ResetEpisode`` with seed n does on
  the node; ``reset()`` without one takes the next episode's seed derived from the base
  ``seed`` (``SimulatorConfig.seed``), as the node does.

Options of ``reset``: ``eta0`` and ``nu0`` (default: the scenario's start). Configuration: a
``SimulatorConfig`` (its ``vessel_file``, ``scenario_file``, ``seed``, ``substeps``) or those as
keywords, and ``step_cap`` to shorten episodes.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from asv_model.dynamics import wrap_azimuth
from asv_model.scenario import load_scenario_config
from asv_model.vessel import load_vessel
from asv_sim.sim_config import SimulatorConfig
from asv_sim.simulator import Simulator

ENV_ID = "AsvFreight-v0"
OBSERVATION_NAMES = ("x", "y", "psi", "u", "v", "r")
OBSERVATION_UNITS = ("m", "m", "rad", "m/s", "m/s", "rad/s")


class AsvFreightEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """The freight mission (path following, then docking) of one vessel and scenario."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        sim_config: SimulatorConfig | None = None,
        *,
        vessel_file: str | None = None,
        scenario_file: str | None = None,
        seed: int | None = None,
        step_cap: int | None = None,
    ) -> None:
        """``vessel_file``, ``scenario_file``, ``seed`` override those of ``sim_config`` (the
        simulator's own defaults: the shipped vessel and scenario, base seed 0); ``step_cap``
        replaces the scenario's. Bad values raise ``ConfigError`` naming the field."""
        config = sim_config if sim_config is not None else SimulatorConfig()
        given = {"vessel_file": vessel_file, "scenario_file": scenario_file, "seed": seed}
        changes = {k: (str(v) if k != "seed" else v) for k, v in given.items() if v is not None}
        config = dataclasses.replace(config, **changes)  # validated by SimulatorConfig
        vessel = load_vessel(config.vessel_file or None)
        scenario = load_scenario_config(config.scenario_file or None)
        if step_cap is not None:
            scenario = dataclasses.replace(scenario, step_cap=step_cap)  # validated too
        self.config = config
        self.sim = Simulator(vessel, scenario, config)
        self.vessel = vessel
        self._azimuths = np.array(vessel.azimuth_indices, dtype=int)
        self._fixed_alpha = np.array([t.alpha for t in vessel.thrusters], dtype=float)
        self.action_space = spaces.Box(
            low=np.concatenate([vessel.f_min, vessel.alpha_min[self._azimuths]]),
            high=np.concatenate([vessel.f_max, vessel.alpha_max[self._azimuths]]),
            dtype=np.float64,
        )
        low = np.array([-np.inf, -np.inf, -math.pi, -np.inf, -np.inf, -np.inf])
        self.observation_space = spaces.Box(low=low, high=-low, dtype=np.float64)

    # --- actions --------------------------------------------------------------------------
    def action_of(self, force: Any, alpha: Any) -> np.ndarray:
        """The action of a thruster command (f, alpha: one per thruster, as ``ThrusterCommand``
        carries them), the azimuths' angles expressed in their allowed ranges (a policy may
        command them modulo 2 pi, as the MPC does)."""
        f = np.asarray(force, dtype=float).reshape(-1)
        a = np.asarray(alpha, dtype=float).reshape(-1)
        n = self.vessel.n_thrusters
        if f.shape != (n,) or a.shape != (n,):
            raise ValueError(f"a command has {n} forces and {n} angles, got {f.size}, {a.size}")
        return np.concatenate([f, wrap_azimuth(self.vessel, a)[self._azimuths]])

    def split_action(self, action: Any) -> tuple[np.ndarray, np.ndarray]:
        """(f, alpha) of an action, one of each per thruster (the fixed angles filled in)."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"an action has {self.action_space.shape[0]} numbers (a force per thruster, "
                f"then an angle per azimuth thruster), got {a.size}"
            )
        n = self.vessel.n_thrusters
        alpha = self._fixed_alpha.copy()
        alpha[self._azimuths] = a[n:]
        return a[:n], alpha

    # --- the Gymnasium API ----------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - {"eta0", "nu0"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}: eta0 and nu0 are known")
        state = self.sim.reset(seed=seed, eta0=options.get("eta0"), nu0=options.get("nu0"))
        info = {
            "episode": state.episode,
            "step": 0,
            "seed": self.sim.seed,
            "projection": state.projection,
            "mode": state.mode,
        }
        return np.array(state.s), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        force, alpha = self.split_action(action)
        result = self.sim.step(force, alpha)
        info = dict(result.info)
        # a step's info is a function of (seed, actions) only: the running episode count is
        # reset's (Gymnasium's determinism check compares two runs of one seed)
        del info["episode"]
        info.update(
            stage_cost=result.stage_cost,
            breakdown=result.breakdown,
            mode=result.mode,
            clipped=result.clipped,
            rejected=result.rejected,
            applied_force=result.applied_force,
            applied_alpha=result.applied_alpha,
        )
        obs = np.array(result.state.s)
        return obs, -float(result.stage_cost), result.terminated, result.truncated, info


def register() -> None:
    """Register ``AsvFreight-v0`` (once; importing this module does it)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=f"{__name__}:AsvFreightEnv")


register()

__all__ = ["ENV_ID", "OBSERVATION_NAMES", "OBSERVATION_UNITS", "AsvFreightEnv", "register"]
