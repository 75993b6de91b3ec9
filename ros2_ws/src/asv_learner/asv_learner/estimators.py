"""Gradient estimators of J(theta) from a batch of closed-loop episodes, ROS-free.

Each returns dJ/dz in theta's normalised coordinates z = (theta - theta_0) / scale
(``asv_mpc_controller.theta.ThetaCoordinates``, given per vessel), the coordinates the step
rule works in and the finite-difference truth (:mod:`asv_learner.gradient_truth`) is
measured in.

- :class:`LstdDpgEstimator`: the paper's MPC-LSTD-based compatible DPG (Algorithm 1, eqs.
  ``lstdq_1``, ``lstdq_2``, ``new_theta``): m episodes with action exploration, LSTD critic
  and advantage weights w, gradient E_m sum_k grad_theta pi grad_theta pi^T w. Issue 24's
  options (``LearnerConfig.dpg_form``, ``critic_target``, ``dpg_step``): the whitened form
  with the exploration's own Sigma_k (space "gaussian"), the Monte-Carlo target, and w
  itself (the natural gradient) as the direction (:mod:`asv_learner.compatible_dpg`; the
  estimate says so, ``GradientEstimate.natural``, for the step rule).
- :class:`FiniteDifferenceEstimator`: central differences along theta's entries with the
  pairs shared out by each entry's seed-to-seed spread (stratified, Neyman allocation).
- :class:`ParameterSpaceEstimator`: theta perturbed per episode, no action noise.
  P antithetic pairs theta +- sigma delta_p share a disturbance seed (common random numbers:
  the pair's difference is free of the seed's own cost level); the directions delta_p are
  orthogonal (rows of a random orthogonal matrix times sqrt(n), so E[delta delta^T] = I)
  and the estimate is the mean over pairs of (J+ - J-) / (2 sigma) delta_p: an unbiased
  estimate of the gradient of J smoothed over a Gaussian of width sigma, the scale at which
  the finite-difference truth is taken (J jumps between closed-loop branches at finer ones).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from asv_learner.compatible_dpg import CriticTarget, DpgForm, compatible_dpg
from asv_learner.config import LearnerConfig
from asv_learner.dpg import compatible_dpg_gradient, feature_map_from_config
from asv_learner.lstd import lstd_advantage, lstd_critic
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.seeds import episode_seed
from asv_model.vessel import load_vessel
from asv_mpc_controller.exploration import ExplorationConfig, exploration_covariance
from asv_mpc_controller.theta import DEFAULT_COORDINATES, THETA, ThetaCoordinates

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class GradientEstimate:
    """dJ/dz with its standard error where the estimator has one, and what it used."""

    gradient: FloatArray  # dJ/dz (normalised coordinates); w_z if natural
    standard_error: FloatArray | None
    batch_cost: float  # mean J of the batch's episodes (with their perturbation/exploration)
    details: dict[str, Any] = field(default_factory=dict)
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES  # the z the gradient is in
    # the gradient is w_z, the natural gradient in z (LearnerConfig.dpg_step natural): a
    # direction, scale * w_z in theta's units, not dJ/dz (experiment.StepRule reads it)
    natural: bool = False

    @property
    def gradient_theta(self) -> FloatArray:
        """dJ/dtheta (theta's own units)."""
        return self.gradient / self.coordinates.scale


class GradientEstimator(Protocol):
    name: str

    def plan(
        self,
        theta: FloatArray,
        update_index: int,
        base_seed: int,
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> list[EpisodeSpec]:
        """The batch's episodes for an update at ``theta`` (perturbations in ``coordinates``)."""
        ...

    def estimate(
        self,
        theta: FloatArray,
        specs: Sequence[EpisodeSpec],
        outcomes: Sequence[EpisodeOutcome],
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> GradientEstimate:
        """dJ/dz from the planned episodes' outcomes (same order), z in ``coordinates``."""
        ...


# -- parameter space ------------------------------------------------------------------------
def _normalised_compatible_gradient(
    episodes: Sequence[Any],
    v: FloatArray,
    phi: Any,
    gamma: float,
    relative_ridge: float,
    scale: FloatArray,
) -> FloatArray:
    """E_m sum_k grad_z pi grad_z pi^T w_z with w_z of eq. lstdq_2 in normalised coordinates,
    (A + relative_ridge * tr(A)/n I) w_z = b (mean form)."""
    arrays = [e.arrays for e in episodes if e.transitions]
    sens = np.concatenate([d.policy_sensitivities for d in arrays]) * scale[None, :, None]
    noise = np.concatenate([d.actions - d.policy_actions for d in arrays])
    psi = np.einsum("kij,kj->ki", sens, noise)
    td = []
    for d in arrays:
        nxt = np.where(d.terminal[:, None], 0.0, phi(d.next_states)) @ v
        td.append(d.stage_costs + gamma * nxt - phi(d.states) @ v)
    delta = np.concatenate(td)
    a = psi.T @ psi / len(delta)
    b = psi.T @ delta / len(delta)
    lam = relative_ridge * np.trace(a) / a.shape[0]
    w = np.linalg.solve(a + lam * np.eye(a.shape[0]), b)
    total = np.einsum("kij,kj->i", sens, np.einsum("kij,i->kj", sens, w))
    return total / len(arrays)


def orthogonal_directions(count: int, dim: int, rng: np.random.Generator) -> FloatArray:
    """``count`` directions with E[delta delta^T] = I: blocks of ``dim`` orthonormal rows of
    random orthogonal matrices, scaled by sqrt(dim)."""
    rows = []
    while len(rows) < count:
        q, r = np.linalg.qr(rng.normal(size=(dim, dim)))
        q = q * np.sign(np.diag(r))  # Haar-distributed
        rows.extend(q.T[: count - len(rows)])
    return np.sqrt(dim) * np.array(rows)


def antithetic_pair(
    theta: FloatArray, offset_z: FloatArray, seed: int, tag: str, coordinates: ThetaCoordinates
) -> list[EpisodeSpec]:
    """theta + offset and theta - offset (normalised units, kept in the box) on one seed."""
    return [
        EpisodeSpec(tuple(coordinates.moved(theta, sign * offset_z)), seed, tag=f"{tag} {mark}")
        for sign, mark in ((1.0, "+"), (-1.0, "-"))
    ]


def pair_differences(
    outcomes: Sequence[EpisodeOutcome], coordinates: ThetaCoordinates
) -> list[tuple[float, FloatArray]]:
    """Per antithetic pair (outcomes in order +, -, +, -, ...): J+ - J- and the actual
    distance between its two thetas in normalised units (the box may have clipped a side)."""
    out = []
    for p in range(len(outcomes) // 2):
        plus, minus = outcomes[2 * p], outcomes[2 * p + 1]
        dz = coordinates.distance(plus.spec.theta, minus.spec.theta)
        out.append((plus.cost - minus.cost, dz))
    return out


@dataclass(frozen=True)
class ParameterSpaceEstimator:
    """Antithetic, orthogonal parameter perturbations on shared seeds (module docstring)."""

    pairs: int = 6
    sigma: float = 0.1  # perturbation size in normalised units
    orthogonal: bool = True
    name: str = "parameter_space"

    def __post_init__(self) -> None:
        if self.pairs < 1:
            raise ValueError("pairs: must be >= 1")
        if not self.sigma > 0:
            raise ValueError("sigma: must be > 0")

    def directions(self, update_index: int, base_seed: int, dim: int) -> FloatArray:
        rng = np.random.default_rng(episode_seed(base_seed, update_index, 0, "exploration"))
        if self.orthogonal:
            return orthogonal_directions(self.pairs, dim, rng)
        return rng.normal(size=(self.pairs, dim))

    def plan(
        self,
        theta: FloatArray,
        update_index: int,
        base_seed: int,
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> list[EpisodeSpec]:
        theta = np.asarray(theta, dtype=float)
        deltas = self.directions(update_index, base_seed, theta.size)
        specs = []
        for p, delta in enumerate(deltas):
            seed = episode_seed(base_seed, update_index, p)
            tag = f"u{update_index} pair {p}"
            specs += antithetic_pair(theta, self.sigma * delta, seed, tag, coordinates)
        return specs

    def estimate(
        self,
        theta: FloatArray,
        specs: Sequence[EpisodeSpec],
        outcomes: Sequence[EpisodeOutcome],
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> GradientEstimate:
        theta = np.asarray(theta, dtype=float)
        if len(outcomes) != 2 * self.pairs or len(specs) != len(outcomes):
            raise ValueError(f"expected {2 * self.pairs} outcomes, got {len(outcomes)}")
        contributions = []
        for difference, dz in pair_differences(outcomes, coordinates):
            span = float(dz @ dz)
            if span == 0.0:
                continue
            # (J+ - J-) projected on the pair's own direction: (J+ - J-) dz / ||dz||^2 * n / P
            contributions.append(difference * dz / span * theta.size)
        if not contributions:
            raise ValueError("every perturbation pair collapsed onto theta's bounds")
        c = np.array(contributions)
        se = c.std(axis=0, ddof=1) / np.sqrt(len(c)) if len(c) > 1 else None
        costs = [o.cost for o in outcomes]
        return GradientEstimate(
            coordinates=coordinates,
            gradient=c.mean(axis=0),
            standard_error=se,
            batch_cost=float(np.mean(costs)),
            details={
                "pair_differences": [
                    float(a - b) for a, b in zip(costs[::2], costs[1::2], strict=True)
                ],
                # each pair's own estimate: their mean is the gradient (subsampled by
                # benchmarks/estimator_batch_size.py for the cosine against the batch size)
                "pair_contributions": c.tolist(),
            },
        )


# -- coordinate finite differences ---------------------------------------------------------
# Where the pairs go by default: each entry's per-seed spread of its central difference at
# theta_0 (the finite-difference truth's standard errors on seeds 8-15 times sqrt(8), rounded;
# docs/learning.md item 9). theta_l's two entries vary 5-10 times more from seed to seed than the
# others (an episode leaving S), so most pairs go there.
DEFAULT_ALLOCATION = (740, 420, 135, 83, 126, 112, 81, 117, 122, 59, 80, 74, 55, 67)


def allocate_pairs(pairs: int, weights: Sequence[float]) -> NDArray[np.int64]:
    """Pairs per entry: one each, the rest greedily where the variance of the mean falls most
    (weights^2 / n -> weights^2 / (n + 1): Neyman allocation for spreads ``weights``)."""
    w = np.asarray(weights, dtype=float)
    if pairs < w.size:
        raise ValueError(f"pairs: must be >= {w.size} (one per entry)")
    if w.shape != (THETA.size,) or not np.all(w > 0):
        raise ValueError(f"allocation: must be {THETA.size} weights > 0")
    n = np.ones(w.size, dtype=np.int64)
    for _ in range(pairs - w.size):
        n[np.argmax(w**2 / n - w**2 / (n + 1))] += 1
    return n


@dataclass(frozen=True)
class FiniteDifferenceEstimator:
    """Central differences along theta's entries, one disturbance seed per pair (common random
    numbers within the pair), P pairs shared out by ``allocate_pairs`` (stratified: entry i's
    derivative is the mean of its n_i pairs, (J+ - J-) / (2 step)). The same measurement as
    the finite-difference truth, on the batch's own seeds and with P pairs instead of 14 S."""

    pairs: int = 24
    step: float = 0.2  # h in normalised units (the truth's)
    allocation: tuple[float, ...] = DEFAULT_ALLOCATION
    name: str = "finite_difference"

    def __post_init__(self) -> None:
        if not self.step > 0:
            raise ValueError("step: must be > 0")
        allocate_pairs(self.pairs, self.allocation)  # raises on a bad P or allocation

    def entries(self) -> NDArray[np.int64]:
        """The entry of each pair, in order."""
        return np.repeat(
            np.arange(len(self.allocation)), allocate_pairs(self.pairs, self.allocation)
        )

    def plan(
        self,
        theta: FloatArray,
        update_index: int,
        base_seed: int,
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> list[EpisodeSpec]:
        theta = np.asarray(theta, dtype=float)
        specs = []
        for p, entry in enumerate(self.entries()):
            seed = episode_seed(base_seed, update_index, p)
            offset = np.zeros(theta.size)
            offset[entry] = self.step
            tag = f"u{update_index} entry {entry}"
            specs += antithetic_pair(theta, offset, seed, tag, coordinates)
        return specs

    def estimate(
        self,
        theta: FloatArray,
        specs: Sequence[EpisodeSpec],
        outcomes: Sequence[EpisodeOutcome],
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> GradientEstimate:
        """Each pair's entry is read from its two thetas (so recorded pairs in any number
        and order give the same estimate: the offline update)."""
        if len(outcomes) % 2 or len(specs) != len(outcomes) or not outcomes:
            raise ValueError(f"expected pairs of outcomes, got {len(outcomes)}")
        slopes: list[list[float]] = [[] for _ in self.allocation]
        for p, (difference, dz) in enumerate(pair_differences(outcomes, coordinates)):
            moved = np.flatnonzero(dz)  # a side clipped by the box: one-sided then
            if moved.size > 1:
                raise ValueError(f"pair {p} differs in {moved.size} entries, not in one")
            if moved.size == 1:
                slopes[moved[0]].append(difference / dz[moved[0]])
        if any(not s for s in slopes):
            raise ValueError("an entry's every pair collapsed onto theta's bounds")
        gradient = np.array([np.mean(s) for s in slopes])
        se = None
        if all(len(s) > 1 for s in slopes):
            se = np.array([np.std(s, ddof=1) / np.sqrt(len(s)) for s in slopes])
        costs = [o.cost for o in outcomes]
        return GradientEstimate(
            coordinates=coordinates,
            gradient=gradient,
            standard_error=se,
            batch_cost=float(np.mean(costs)),
            details={"pairs_per_entry": [len(s) for s in slopes], "slopes": slopes},
        )


# -- LSTD-DPG -------------------------------------------------------------------------------
@dataclass(frozen=True)
class LstdDpgEstimator:
    """The paper's compatible DPG with an LSTD critic (module docstring)."""

    episodes: int = 10
    exploration: ExplorationConfig = field(default_factory=lambda: ExplorationConfig(enabled=True))
    config: LearnerConfig = field(default_factory=LearnerConfig)
    decay: float = 1.0  # exploration std times decay**(update_index - 1)
    # > 0: w is solved in normalised coordinates (grad_z pi = scale * grad_theta pi) with a
    # ridge of relative_ridge * trace / n (the paper: 0, the absolute config.ridge in theta)
    relative_ridge: float = 0.0
    # whitened form: the vessel and action coordinates Sigma_k is re-evaluated for (None: the
    # shipped vessel; the MPC's default coordinates)
    vessel_file: str | None = None
    action_coordinates: str = "cartesian"
    name: str = "lstd_dpg"

    def plan(
        self,
        theta: FloatArray,
        update_index: int,
        base_seed: int,
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> list[EpisodeSpec]:
        t = tuple(float(v) for v in np.asarray(theta, dtype=float))
        scale = self.decay ** (update_index - 1)
        exploration = dataclasses.replace(
            self.exploration,
            std_fraction=self.exploration.std_fraction * scale,
            angle_std=self.exploration.angle_std * scale,
        )
        return [
            EpisodeSpec(
                t,
                episode_seed(base_seed, update_index, i),
                exploration=exploration,
                exploration_seed=episode_seed(base_seed, update_index, i, "exploration"),
                transitions=True,
                tag=f"u{update_index} episode {i}",
            )
            for i in range(self.episodes)
        ]

    def estimate(
        self,
        theta: FloatArray,
        specs: Sequence[EpisodeSpec],
        outcomes: Sequence[EpisodeOutcome],
        coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    ) -> GradientEstimate:
        used = [o for o in outcomes if o.episode is not None and o.episode.transitions]
        episodes = [o.episode for o in used if o.episode is not None]
        if not episodes:
            raise ValueError("no episode with transitions")
        cfg = self.config
        if (
            cfg.dpg_form is not DpgForm.PAPER
            or cfg.critic_target is not CriticTarget.LSTD
            or cfg.dpg_step == "natural"
        ):
            return self._estimate_compatible(used, coordinates)
        phi = feature_map_from_config(cfg)
        critic = lstd_critic(
            episodes, phi, gamma=cfg.gamma, ridge=cfg.ridge, averaging=cfg.averaging
        )
        advantage = lstd_advantage(
            episodes, critic, phi, gamma=cfg.gamma, ridge=cfg.ridge, averaging=cfg.averaging
        )
        if self.relative_ridge > 0:
            gradient_z = _normalised_compatible_gradient(
                episodes, critic.solution, phi, cfg.gamma, self.relative_ridge, coordinates.scale
            )
        else:
            gradient_z = compatible_dpg_gradient(episodes, advantage.solution) * coordinates.scale
        return GradientEstimate(
            coordinates=coordinates,
            gradient=gradient_z,
            standard_error=None,
            batch_cost=float(np.mean([o.cost for o in outcomes])),
            details={
                "critic_condition": critic.condition_number,
                "advantage_condition": advantage.condition_number,
                "xi_sum": [o.singularity_cost for o in outcomes],
            },
        )

    def covariances(self, outcomes: Sequence[EpisodeOutcome]) -> list[FloatArray]:
        """Sigma_k of every usable transition, re-evaluated from the recorded pi(s_k) with
        each episode's own exploration config (space "gaussian"; the rollout starts every
        episode at episode index 0, so no per-episode decay applies)."""
        vessel = load_vessel(self.vessel_file)
        out = []
        for o in outcomes:
            exploration = o.spec.exploration
            if not (exploration.enabled and exploration.space == "gaussian"):
                raise ValueError(
                    f"{o.spec.tag}: the whitened form needs gaussian exploration, got "
                    f"{exploration.space!r} (enabled {exploration.enabled})"
                )
            if exploration.correlation_time != 0.0:
                raise ValueError(f"{o.spec.tag}: the whitened form needs white noise")
            assert o.episode is not None
            actions = o.episode.arrays.policy_actions
            out.append(
                exploration_covariance(vessel, self.action_coordinates, exploration, actions)
            )
        return out

    def _estimate_compatible(
        self, outcomes: Sequence[EpisodeOutcome], coordinates: ThetaCoordinates
    ) -> GradientEstimate:
        cfg = self.config
        episodes = [o.episode for o in outcomes if o.episode is not None]
        covs = self.covariances(outcomes) if cfg.dpg_form is DpgForm.WHITENED else None
        res = compatible_dpg(
            episodes,
            feature_map_from_config(cfg),
            form=cfg.dpg_form,
            critic_target=cfg.critic_target,
            gamma=cfg.gamma,
            ridge=max(self.relative_ridge, 1e-9),  # relative to trace / n
            critic_ridge=cfg.ridge,
            covariances=covs,
            scale=coordinates.scale,
        )
        natural = cfg.dpg_step == "natural"
        direction = res.natural_gradient if natural else res.gradient
        return GradientEstimate(
            coordinates=coordinates,
            gradient=np.array(direction),
            natural=natural,
            standard_error=None,
            batch_cost=float(np.mean([o.cost for o in outcomes])),
            details={
                "critic_condition": res.critic_condition,
                "advantage_condition": res.advantage_condition,
                "dpg_form": res.form.value,
                "critic_target": res.critic_target.value,
                "dpg_step": cfg.dpg_step,
                "gradient": res.gradient.tolist(),
                "natural_gradient": res.natural_gradient.tolist(),
                "xi_sum": [o.singularity_cost for o in outcomes],
            },
        )
