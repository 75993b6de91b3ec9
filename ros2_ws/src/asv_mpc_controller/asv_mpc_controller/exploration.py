"""Exploration for learning (docs/design.md §5): a = pi_theta(s) + e, projected onto the inputs.

Space "gaussian" is the one whose noise the compatible DPG can account for exactly: e is
zero-mean Gaussian with a covariance Sigma(pi) known per step (:func:`exploration_covariance`,
which the learner re-evaluates from the recorded pi_theta(s_k)), never clipped by construction
of Sigma -- its spread is kept ``margin`` standard deviations inside the admissible set, so a
sample leaves it with probability <= exp(-margin^2 / 2) (3.4e-4 at 4) and only then is
projected (counted in :attr:`Exploration.stats`). pi itself may lie outside the set (the MPC's
smoothed sector constraint admits a superset, counted as "policy_outside"): its margin is then
0, that azimuth is not explored and its projection is pi's, not the noise's. Cartesian azimuth
force: a 2-D Gaussian with a radial std (``std_fraction`` of the thrust range) and a tangential
one (``angle_std`` rad times the thrust), both shrunk by one factor to keep the margin to the
disc and to the forbidden sector; tunnel and polar coordinates: one std per coordinate, shrunk
to the margin to its box. An azimuth at (near) zero thrust is not explored (its Sigma block is 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from asv_common.config_io import require
from asv_model.dynamics import cartesian_to_polar, polar_to_cartesian
from asv_model.vessel import VesselConfig


@dataclass(frozen=True)
class ExplorationConfig:
    enabled: bool = False  # off outside learning
    # "physical" (default): noise on each thruster's thrust magnitude and on each azimuth's
    # angle, kept off the singular configurations; "action": Gaussian on every action coordinate
    # (the paper's literal a = pi + e; in Cartesian coordinates it randomises an azimuth's angle
    # at low thrust: measured sum of xi per episode 69-519 at 5 % against ~4 without noise)
    # "gaussian": zero-mean Gaussian with the known covariance of exploration_covariance
    space: Literal["physical", "action", "gaussian"] = "physical"
    # std of the thrust noise as a fraction of each thruster's force range ("physical"), or of
    # each action coordinate's range ("action")
    std_fraction: float = 0.05
    angle_std: float = 0.05  # std of an azimuth's angle noise (rad), "physical" only
    # correlation time of the noise in steps: AR(1) e_k = c e_(k-1) + sqrt(1 - c^2) n_k with
    # c = exp(-1 / correlation_time); 0 = white (independent per step)
    correlation_time: float = 0.0
    seed: int = 0
    # the controller node's noise seed of an episode: derived from (seed, episode id) when
    # true (reproducible across controller restarts), else ``seed`` as given (the learner sets
    # it per episode spec: the noise is then the same whichever worker runs the episode)
    derive_seed: bool = True
    # "gaussian": the noise's std is at most (distance of pi to the admissible set's boundary)
    # / margin, so a sample leaves the set with probability <= exp(-margin^2 / 2)
    margin: float = 4.0

    def __post_init__(self) -> None:
        require(
            self.space in ("physical", "action", "gaussian"),
            "exploration.space",
            "physical, action or gaussian",
        )
        require(
            math.isfinite(self.margin) and self.margin > 0.0, "exploration.margin", "must be > 0"
        )
        require(self.std_fraction >= 0.0, "exploration.std_fraction", "must be >= 0")
        require(self.angle_std >= 0.0, "exploration.angle_std", "must be >= 0")
        require(self.correlation_time >= 0.0, "exploration.correlation_time", "must be >= 0")

    @property
    def correlation(self) -> float:
        """c of the AR(1) noise (0 for white noise)."""
        return math.exp(-1.0 / self.correlation_time) if self.correlation_time > 0 else 0.0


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


_IDLE_THRUST = 1e-6  # N: an azimuth at or below it is not explored (no direction)


def _azimuth_margin(t: Any, fx: float, fy: float) -> float:
    """Distance of (fx, fy) to the boundary of the azimuth's admissible set: the disc
    |f| <= f_max minus the forbidden wedge of half-angle pi - alpha_max (0 outside the set)."""
    mag = math.hypot(fx, fy)
    rel = abs(math.remainder(math.atan2(fy, fx) - t.forbidden_direction, 2 * math.pi))
    beyond = rel - (math.pi - t.alpha_max)  # angle from the wedge's edge (> 0: allowed side)
    if beyond <= 0.0 or mag >= t.f_max:
        return 0.0
    to_wedge = mag * math.sin(beyond) if beyond < math.pi / 2 else mag
    return min(t.f_max - mag, to_wedge)


def exploration_factor(
    vessel: VesselConfig,
    coordinates: str,
    config: ExplorationConfig,
    policy_action: np.ndarray,
) -> np.ndarray:
    """F with Sigma = F F^T of space "gaussian" at the policy action (module docstring)."""
    a = np.asarray(policy_action, dtype=float)
    n = a.size
    out = np.zeros((n, n))
    frac, ang, z = config.std_fraction, config.angle_std, config.margin
    if coordinates == "polar":
        lo = np.concatenate(
            [vessel.f_min, [vessel.thrusters[i].alpha_bounds[0] for i in vessel.azimuth_indices]]
        )
        hi = np.concatenate(
            [vessel.f_max, [vessel.thrusters[i].alpha_bounds[1] for i in vessel.azimuth_indices]]
        )
        nominal = np.concatenate(
            [frac * (vessel.f_max - vessel.f_min), np.full(len(vessel.azimuth_indices), ang)]
        )
        room = np.maximum(np.minimum(a - lo, hi - a), 0.0)
        np.fill_diagonal(out, np.minimum(nominal, room / z))
        return out
    k = 0
    for t in vessel.thrusters:
        if t.kind == "tunnel":
            room = max(min(a[k] - t.f_min, t.f_max - a[k]), 0.0)
            out[k, k] = min(frac * (t.f_max - t.f_min), room / z)
            k += 1
            continue
        fx, fy = a[k], a[k + 1]
        mag = math.hypot(fx, fy)
        if mag > _IDLE_THRUST:
            radial = np.array([fx, fy]) / mag
            tangential = np.array([-radial[1], radial[0]])
            s_r, s_t = frac * (t.f_max - t.f_min), ang * mag
            largest = max(s_r, s_t)
            if largest > 0.0:
                shrink = min(1.0, _azimuth_margin(t, fx, fy) / (z * largest))
                out[k : k + 2, k] = shrink * s_r * radial
                out[k : k + 2, k + 1] = shrink * s_t * tangential
        k += 2
    return out


def exploration_covariance(
    vessel: VesselConfig,
    coordinates: str,
    config: ExplorationConfig,
    policy_actions: np.ndarray,
) -> np.ndarray:
    """Sigma_k of space "gaussian" for each policy action: (n_a,) -> (n_a, n_a), or a batch
    (K, n_a) -> (K, n_a, n_a). What the learner whitens the compatible features with."""
    acts = np.asarray(policy_actions, dtype=float)
    batch = np.atleast_2d(acts)
    factors = np.array([exploration_factor(vessel, coordinates, config, a) for a in batch])
    cov = np.einsum("kij,klj->kil", factors, factors)
    return cov[0] if acts.ndim == 1 else cov


def _singularity(vessel: VesselConfig, alpha: np.ndarray) -> float:
    """1 / det(T T^T) of the thruster directions (xi up to its constants: larger is closer to
    the singular configuration)."""
    cols = [
        [math.cos(a), math.sin(a), t.lx * math.sin(a) - t.ly * math.cos(a)]
        for t, a in zip(vessel.thrusters, alpha, strict=True)
    ]
    thr = np.array(cols).T
    return 1.0 / max(float(np.linalg.det(thr @ thr.T)), 1e-12)


class Exploration:
    """Seeded exploration noise (white or AR(1)-correlated), with the stds of its config (a
    schedule over a run, e.g. the learner's decay per update, sets them: one convention).

    "physical" space: the tunnel's thrust, each azimuth's thrust magnitude (clipped to
    [0, f_max]) and its angle; an angle perturbation that would bring the thrusters closer to
    the singular configuration than twice the policy's own distance is halved (at most three
    times, then dropped), and the result is projected onto the admissible set (forbidden
    sectors). The action keeps its coordinates: a - pi is what the compatible features use.
    """

    def __init__(self, vessel: VesselConfig, coordinates: str, config: ExplorationConfig) -> None:
        self.vessel, self.coordinates, self.config = vessel, coordinates, config
        self._ranges = input_ranges(vessel, coordinates)
        self._force_ranges = np.array([t.f_max - t.f_min for t in vessel.thrusters])
        self._rng = np.random.default_rng(config.seed)
        self._noise: np.ndarray | None = None  # the AR(1) state, unit variance
        #: per-episode counts: steps explored, those where the noise was changed after
        #: sampling (clipped thrust, halved/dropped angle, projection onto the admissible set:
        #: "projected" leaves out a move that is only pi's own, see below), and those where pi
        #: itself lies outside the admissible set ("policy_outside": the MPC's smoothed sector
        #: constraint admits a superset of it, docs/learning.md issue 24; the simulator then
        #: applies its projection, and "gaussian" does not explore that azimuth: margin 0)
        self.stats = dict.fromkeys(
            ("steps", "clipped", "angle_reduced", "projected", "policy_outside"), 0
        )

    def start_episode(self, seed: int | None = None) -> None:
        self._noise = None
        self.stats = dict.fromkeys(self.stats, 0)
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    @property
    def std(self) -> np.ndarray:
        """Std of each action coordinate's noise ("action" space)."""
        return self.config.std_fraction * self._ranges

    def _unit_noise(self, n: int) -> np.ndarray:
        fresh = self._rng.normal(0.0, 1.0, n)
        c = self.config.correlation
        if self._noise is None or self._noise.size != n or c == 0.0:
            self._noise = fresh
        else:
            self._noise = c * self._noise + math.sqrt(1.0 - c * c) * fresh
        return self._noise

    def apply(self, policy_action: np.ndarray) -> np.ndarray:
        policy_action = np.array(policy_action, dtype=float)
        if not self.config.enabled:
            return policy_action
        self.stats["steps"] += 1
        # pi's own move onto the admissible set (0 unless pi is outside it)
        own = project_action(self.vessel, self.coordinates, policy_action) - policy_action
        self.stats["policy_outside"] += int(np.max(np.abs(own), initial=0.0) > 1e-6)
        if self.config.space == "action":
            noisy = policy_action + self._unit_noise(policy_action.size) * self.std
            return self._project(noisy, own)
        if self.config.space == "gaussian":
            factor = exploration_factor(self.vessel, self.coordinates, self.config, policy_action)
            return self._project(policy_action + factor @ self._unit_noise(policy_action.size), own)
        return self._apply_physical(policy_action)

    def _project(self, action: np.ndarray, own: np.ndarray | None = None) -> np.ndarray:
        """The projection of ``action``, counted as "projected" when it moved the action by
        more than round-off (the MPC's own action may sit 1e-9 past a bound) and by more than
        ``own``, pi's own move (an unexplored block of "gaussian" keeps pi: its move is not
        the noise's)."""
        out = project_action(self.vessel, self.coordinates, action)
        moved = out - action
        left = np.max(np.abs(moved), initial=0.0) > 1e-6
        if own is not None:
            left = left and np.max(np.abs(moved - own), initial=0.0) > 1e-6
        self.stats["projected"] += int(left)
        return out

    def _apply_physical(self, a: np.ndarray) -> np.ndarray:
        v, cfg = self.vessel, self.config
        n_az = len(v.azimuth_indices)
        noise = self._unit_noise(v.n_thrusters + n_az)
        f_std = cfg.std_fraction * self._force_ranges
        a_std = cfg.angle_std
        force, alpha = self._polar(a)
        raw = force + f_std * noise[: v.n_thrusters]
        force = np.clip(raw, v.f_min, v.f_max)
        self.stats["clipped"] += int(np.max(np.abs(force - raw), initial=0.0) > 1e-6)
        d_alpha = np.zeros(v.n_thrusters)
        d_alpha[list(v.azimuth_indices)] = a_std * noise[v.n_thrusters :]
        limit = 2.0 * _singularity(v, alpha)
        reduced = False
        for _ in range(3):
            if _singularity(v, alpha + d_alpha) <= limit:
                break
            d_alpha *= 0.5
            reduced = True
        else:
            d_alpha[:] = 0.0
        self.stats["angle_reduced"] += int(reduced)
        return self._project(self._action(force, alpha + d_alpha))

    def _polar(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = self.vessel
        if self.coordinates == "cartesian":
            return cartesian_to_polar(v, a)
        alpha = np.array([t.alpha for t in v.thrusters], dtype=float)
        alpha[list(v.azimuth_indices)] = a[v.n_thrusters :]
        return a[: v.n_thrusters].copy(), alpha

    def _action(self, force: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        v = self.vessel
        if self.coordinates == "cartesian":
            return polar_to_cartesian(v, force, alpha)
        return np.concatenate([force, alpha[list(v.azimuth_indices)]])
