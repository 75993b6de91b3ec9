"""The "real system" F of eq. ``df``: RK4 of eq. ``con-dyn`` with tau_a, plus the RL cost L.

One ``step`` is one transition s_k -> s_{k+1} under a_k (zero-order hold over dt):
L(s_k, a_k) is evaluated on s_k with the applied (sanitised) a_k and P^ref_k = the projection
of s_k; termination is checked on s_{k+1}. ROS-free; the node and the env wrap it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from asv_model.dynamics import discrete_dynamics, thrust_polar, wrap_angle, wrap_azimuth
from asv_model.scenario import Scenario, ScenarioConfig
from asv_model.stage_cost import Mode, StageCost, StageCostBreakdown
from asv_model.vessel import VesselConfig
from asv_sim.disturbance import Disturbance
from asv_sim.sim_config import SimulatorConfig

ANGLE_TOLERANCE = 1e-9  # rad: an azimuth moved by less than this is not reported as clipped


def _frozen(values: Any) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.setflags(write=False)
    return out


def derive_seed(base_seed: int, episode: int) -> int:
    """Disturbance seed of an episode from the base seed and the episode id (deterministic)."""
    return int(np.random.SeedSequence([base_seed, episode]).generate_state(1)[0])


@dataclass(frozen=True, eq=False)
class SimState:
    """s_k = [x, y, psi, u, v, r] (psi wrapped to (-pi, pi]) and its bookkeeping."""

    episode: int
    step: int
    time: float  # k dt since the reset (s)
    s: np.ndarray
    projection: float  # arc length of P^ref_k, the path point closest to p_k (searched forward)
    mode: Mode

    @property
    def eta(self) -> np.ndarray:
        return self.s[:3]

    @property
    def nu(self) -> np.ndarray:
        return self.s[3:6]


@dataclass(frozen=True, eq=False)
class Command:
    """A thruster command after sanitising: what is actually applied."""

    force: np.ndarray
    alpha: np.ndarray
    clipped: bool = False
    rejected: bool = False
    reason: str = ""


@dataclass(frozen=True, eq=False)
class StepResult:
    """Outcome of one transition; ``mode`` is the mode of the new state (breakdown.mode: of L)."""

    state: SimState
    stage_cost: float
    breakdown: StageCostBreakdown
    mode: Mode
    terminated: bool
    truncated: bool
    done: bool
    clipped: bool
    rejected: bool
    applied_force: np.ndarray
    applied_alpha: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)


def sanitize_command(
    vessel: VesselConfig, force: Any, alpha: Any, previous_alpha: np.ndarray
) -> Command:
    """Reject non-finite commands (zero thrust, azimuths held), clip the rest to the bounds.

    Forces are clipped to [f_min, f_max]; angles are brought into their allowed ranges by
    ``wrap_azimuth`` (a multiple of 2 pi is not a clip; a move out of the forbidden sector or
    a tunnel angle other than its fixed one is).
    """
    n = vessel.n_thrusters
    f = np.asarray(force, dtype=float).reshape(-1)
    a = np.asarray(alpha, dtype=float).reshape(-1)
    if f.shape != (n,) or a.shape != (n,):
        raise ValueError(f"command needs {n} forces and {n} angles, got {f.size} and {a.size}")
    zero = np.clip(np.zeros(n), vessel.f_min, vessel.f_max)
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(a))):
        return Command(
            _frozen(zero), _frozen(previous_alpha), rejected=True, reason="non-finite command"
        )
    f_applied = np.clip(f, vessel.f_min, vessel.f_max)
    a_applied = wrap_azimuth(vessel, a)
    angle_moved = np.abs(np.asarray(wrap_angle(a_applied - a))) > ANGLE_TOLERANCE
    reasons = []
    if np.any(f_applied != f):
        reasons.append(f"force clipped at thruster(s) {np.flatnonzero(f_applied != f).tolist()}")
    if np.any(angle_moved):
        reasons.append(f"angle clipped at thruster(s) {np.flatnonzero(angle_moved).tolist()}")
    return Command(_frozen(f_applied), _frozen(a_applied), bool(reasons), False, "; ".join(reasons))


class Simulator:
    """Episodes of the freight mission on one vessel and scenario."""

    def __init__(
        self,
        vessel: VesselConfig,
        scenario_config: ScenarioConfig,
        sim_config: SimulatorConfig | None = None,
    ) -> None:
        self.vessel = vessel
        self.config = sim_config if sim_config is not None else SimulatorConfig()
        self.scenario = Scenario(scenario_config, vessel.radius)
        self.dt = scenario_config.dt
        self.cost = StageCost(vessel, self.scenario)
        self.disturbance = Disturbance(scenario_config.disturbance, self.config.seed, self.dt)
        self._dynamics = discrete_dynamics(vessel, self.dt, self.config.substeps)
        f_sym = ca.SX.sym("f", vessel.n_thrusters)
        a_sym = ca.SX.sym("alpha", vessel.n_thrusters)
        self._thrust = ca.Function("tau", [f_sym, a_sym], [thrust_polar(vessel, f_sym, a_sym)])
        self.initial_alpha = _frozen(wrap_azimuth(vessel, np.zeros(vessel.n_thrusters)))
        self._state: SimState | None = None
        self._alpha = self.initial_alpha
        self._done = False
        self.episode = 0
        self.seed: int | None = None

    # --- episode --------------------------------------------------------------------------
    @property
    def state(self) -> SimState:
        if self._state is None:
            raise RuntimeError("no episode: call reset() first")
        return self._state

    @property
    def done(self) -> bool:
        return self._done

    @property
    def started(self) -> bool:
        return self._state is not None

    @property
    def applied_alpha(self) -> np.ndarray:
        """Azimuth angles of the last applied command (held when a command is rejected)."""
        return self._alpha

    def reset(self, seed: int | None = None, eta0: Any = None, nu0: Any = None) -> SimState:
        """Start the next episode from (eta0, nu0) (default: the scenario's start A, drawn per
        seed within ``start_pose_spread`` where the scenario has one). The episode seed sets
        the disturbance (white noise, current direction, Gauss-Markov force) and the start."""
        cfg = self.scenario.config
        given_eta = None if eta0 is None else np.asarray(eta0, dtype=float).reshape(-1)
        nu = np.asarray(cfg.start_velocity if nu0 is None else nu0, dtype=float).reshape(-1)
        if (given_eta is not None and given_eta.shape != (3,)) or nu.shape != (3,):
            raise ValueError("eta0 and nu0 need 3 elements each")
        if not ((given_eta is None or np.all(np.isfinite(given_eta))) and np.all(np.isfinite(nu))):
            raise ValueError("eta0 and nu0 must be finite")
        self.episode += 1
        self.seed = derive_seed(self.config.seed, self.episode) if seed is None else int(seed)
        eta = self.scenario.start_pose_for_seed(self.seed) if given_eta is None else given_eta
        self.disturbance.reset(self.seed)
        s = np.concatenate([eta, nu])
        s[2] = wrap_angle(s[2])
        path = self.scenario.path
        projection = path.project(s[:2], 0.0, window=path.length + 1.0)
        self._state = SimState(self.episode, 0, 0.0, _frozen(s), projection, self.cost.mode(s))
        self._alpha = self.initial_alpha
        self._done = False
        return self._state

    def reference_horizon(self, horizon: int) -> np.ndarray:
        """P^ref_i, i = 0..N-1, from the current projection (docs/design.md §2)."""
        return self.scenario.reference_horizon(self.state.projection, horizon)

    def reference_point(self) -> np.ndarray:
        """P^ref_k of the current state."""
        return self.scenario.path.point_at_arclength(self.state.projection)

    # --- transition -----------------------------------------------------------------------
    def step(self, force: Any, alpha: Any) -> StepResult:
        """Apply a_k = (f, alpha) over dt; see the module docstring for the timing of L."""
        current = self.state
        if self._done:
            raise RuntimeError(f"episode {self.episode} is done: call reset() before step()")
        cmd = sanitize_command(self.vessel, force, alpha, self._alpha)
        reference = self.reference_point()
        breakdown = self.cost(current.s, cmd.force, cmd.alpha, reference)
        tau = self._thrust(cmd.force, cmd.alpha).full().ravel()
        tau_a = self.disturbance.sample(float(current.s[2]))
        s_next = self._dynamics(current.s, tau + tau_a).full().ravel()
        if not np.all(np.isfinite(s_next)):
            raise FloatingPointError(f"non-finite state after step {current.step}: {s_next}")
        s_next[2] = wrap_angle(s_next[2])
        cfg = self.scenario.config
        projection = self.scenario.path.project(
            s_next[:2], current.projection, cfg.projection_window
        )
        k = current.step + 1
        state = SimState(
            self.episode, k, k * self.dt, _frozen(s_next), projection, self.cost.mode(s_next)
        )
        terminated = self.scenario.is_docked(state.eta, state.nu)
        truncated = (not terminated) and k >= cfg.step_cap
        if truncated:
            breakdown = breakdown.with_terminal(cfg.truncation_cost)
        self._state = state
        self._alpha = cmd.alpha
        self._done = terminated or truncated
        speed = float(np.linalg.norm(state.nu))
        info: dict[str, Any] = {
            "episode": self.episode,
            "step": k,
            "projection": projection,
            "reference": reference,
            "dock_distance_sq": self.scenario.dock_distance_sq(state.eta),
            "speed": speed,
            "tau": tau,
            "tau_a": tau_a,
            "reason": cmd.reason,
            "failed": truncated,
            "seed": self.seed,
        }
        if self._done:
            info["terminal_speed"] = speed
        return StepResult(
            state=state,
            stage_cost=breakdown.total,
            breakdown=breakdown,
            mode=state.mode,
            terminated=terminated,
            truncated=truncated,
            done=self._done,
            clipped=cmd.clipped,
            rejected=cmd.rejected,
            applied_force=cmd.force,
            applied_alpha=cmd.alpha,
            info=info,
        )


__all__ = [
    "Command",
    "SimState",
    "Simulator",
    "StepResult",
    "derive_seed",
    "sanitize_command",
]
