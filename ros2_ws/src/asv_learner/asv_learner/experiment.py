"""The learning experiment, ROS-free: estimate, step, check safety, evaluate -- per update.

One update at theta (1-based index u):

1. the estimator plans its batch (:mod:`asv_learner.estimators`); the runner runs it;
2. the gradient estimate g = dJ/dz in normalised coordinates (optionally averaged with the
   previous updates' estimates, ``momentum``); the step rule (:class:`StepRule`):
   ``trust_region`` (default) dz = -learning_rate * g, its norm capped at ``trust_region``, or
   ``paper``, the paper's literal theta <- theta - learning_rate * grad_theta J in theta's own
   units (eq. update theta), no cap;
3. safe update: the candidate theta + scale * dz, projected onto theta's box
   (``ExperimentConfig.coordinates``: the vessel's scale), is evaluated without exploration
   on the fixed evaluation seeds; it is taken only if every one of those episodes docks,
   never comes within r_n + r0 of an obstacle and never leaves S while docking. Otherwise
   the step is halved (``backtracks`` times) and then rejected (theta kept); the record says
   which. With ``ExperimentConfig.refuse_worse`` a safe candidate is also refused (and the step
   halved) when its evaluation J rises by more than the evaluation's own noise: on the
   evaluation seeds, the paired differences d_s = J_candidate(s) - J_current(s) (the same
   seeds: the seed-to-seed spread of J cancels) have a mean above ``worse_z`` times their
   standard error SD(d) / sqrt(n). Each update counts its refusals (unsafe and worse);
4. the accepted candidate's evaluation is the learning curve's point for update u (the same
   seeds for every update, disjoint from the training seeds, so J there is comparable across
   updates and never the noisy batch J of perturbed or exploring episodes).

The runner is anything with ``run_many(specs) -> outcomes`` in the same order: the ROS-free
:class:`~asv_learner.rollout.ParallelRunner` or the learner node's episodes over ROS.
:func:`run_experiment` drives a whole run (the initial evaluation, then the updates) for
both: the learner node passes itself as the runner, resumes from its checkpoint with
``first_update`` / ``previous_gradient``, and does its ROS work (status, theta push,
checkpoint, ``learning_update``) in the hooks.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from asv_learner.episode_record import EpisodeRecord
from asv_learner.estimators import GradientEstimator
from asv_learner.learner_phase import LearnerPhase
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.seeds import episode_seed
from asv_mpc_controller.theta import DEFAULT_COORDINATES, ThetaCoordinates, validate_theta

FloatArray = NDArray[np.float64]


class EpisodeRunner(Protocol):
    def run_many(self, specs: Sequence[EpisodeSpec]) -> list[EpisodeOutcome]: ...


#: the step rules (:class:`StepRule`)
StepRuleName = Literal["trust_region", "paper"]


@dataclass(frozen=True)
class StepRule:
    """The step from the gradient estimate g = dJ/dz, by ``rule``:

    - ``trust_region`` (the default): dz = -learning_rate * g in theta's normalised
      coordinates z = (theta - theta_0) / scale, shortened to ||dz||_2 <= trust_region;
    - ``paper``: the paper's step as it states it, theta <- theta - learning_rate *
      grad_theta J (eq. update theta) in theta's own units, grad_theta J = g / scale, no
      trust region (``trust_region`` is unused): dz = -learning_rate * g / scale^2.

    Either is projected onto theta's box when taken (``ThetaCoordinates.moved``, the
    controller's box); momentum and the safety evaluation's halvings apply to both.
    learning_rate's default 0.01 is the trust-region rule's, per unit of z (docs/design.md
    §5); the paper states no alpha (its Table 1 has none), so with ``paper`` it is to be
    chosen in theta's units.
    """

    learning_rate: float = 0.01  # alpha (eq. update theta), per unit of z or theta by the rule
    trust_region: float = 0.2  # the trust_region rule's cap on ||dz||_2
    momentum: float = 0.0  # g used = momentum * previous + (1 - momentum) * estimate
    backtracks: int = 2  # halvings of a step whose candidate fails the safety evaluation
    rule: StepRuleName = "trust_region"  # or "paper": eq. update theta as the paper states it

    def __post_init__(self) -> None:
        if not self.learning_rate > 0:
            raise ValueError("learning_rate: must be > 0")
        if not self.trust_region > 0:
            raise ValueError("trust_region: must be > 0")
        if not 0.0 <= self.momentum < 1.0:
            raise ValueError("momentum: must be in [0, 1)")
        if self.backtracks < 0:
            raise ValueError("backtracks: must be >= 0")
        if self.rule not in ("trust_region", "paper"):
            raise ValueError(f"rule: must be trust_region or paper, got {self.rule!r}")

    def step(
        self, gradient_z: FloatArray, coordinates: ThetaCoordinates, *, natural: bool = False
    ) -> tuple[FloatArray, bool]:
        """The step in z and whether the trust region shortened it. ``natural``: g is w_z,
        the natural gradient in z (``GradientEstimate.natural``), a direction rather than
        dJ/dz; in theta's units it is scale * w_z (the paper rule steps along that)."""
        g = np.asarray(gradient_z, dtype=float)
        scale = coordinates.scale
        if g.shape != scale.shape:
            raise ValueError(f"gradient: {g.size} entries, theta {scale.size}")
        if not np.all(np.isfinite(g)):
            raise ValueError("gradient: contains NaN or inf; no step")
        if self.rule == "paper":
            direction = g * scale if natural else g / scale  # in theta's units
            return -self.learning_rate * direction / scale, False  # eq. update theta, in z
        dz = -self.learning_rate * g
        norm = float(np.linalg.norm(dz))
        if norm > self.trust_region:
            return dz * (self.trust_region / norm), True
        return dz, False


def evaluation_seeds(base_seed: int, count: int) -> tuple[int, ...]:
    """The fixed seeds of the per-update evaluation (a stream of their own)."""
    return tuple(episode_seed(base_seed, 0, i, "evaluation") for i in range(count))


def heldout_seeds(base_seed: int, count: int) -> tuple[int, ...]:
    """Seeds for a final judgement that neither training nor the per-update evaluation uses."""
    return tuple(episode_seed(base_seed, 0, i, "heldout") for i in range(count))


def is_evaluation_tag(tag: str) -> bool:
    """Whether an episode spec's tag marks an exploration-free evaluation (the initial one, a
    candidate's or the final policy's), not a batch episode."""
    return "evaluation" in tag or "candidate" in tag


def evaluation_specs(theta: FloatArray, seeds: Sequence[int], tag: str) -> list[EpisodeSpec]:
    t = tuple(float(v) for v in theta)
    return [EpisodeSpec(t, int(s), tag=f"{tag} seed {s}") for s in seeds]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Exploration-free episodes of one theta on fixed seeds."""

    theta: FloatArray
    outcomes: tuple[EpisodeOutcome, ...]

    @property
    def costs(self) -> list[float]:
        return [o.cost for o in self.outcomes]

    @property
    def mean_cost(self) -> float:
        return float(np.mean(self.costs))

    @property
    def safe(self) -> bool:
        return all(o.safe for o in self.outcomes)

    @property
    def min_clearance(self) -> float:
        return float(min(o.min_clearance for o in self.outcomes))

    def violations(self) -> str:
        """Why it is not safe ('' when it is)."""
        parts = []
        for o in self.outcomes:
            bad = []
            if not o.docked:
                bad.append("not docked")
            if o.collided:
                bad.append(f"clearance {o.min_clearance:.3f} x (r_n + r0)")
            if o.docking_steps_outside_s:
                bad.append(f"{o.docking_steps_outside_s} docking steps outside S")
            if bad:
                parts.append(f"seed {o.spec.seed}: {', '.join(bad)}")
        return "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        return {
            "J": self.costs,
            "J_mean": self.mean_cost,
            "safe": self.safe,
            "min_clearance": self.min_clearance,
            "docking_steps_outside_S": sum(o.docking_steps_outside_s for o in self.outcomes),
            "docked": sum(o.docked for o in self.outcomes),
            "episodes": [o.summary() for o in self.outcomes],
        }


def evaluate(
    runner: EpisodeRunner, theta: FloatArray, seeds: Sequence[int], tag: str
) -> Evaluation:
    outcomes = runner.run_many(evaluation_specs(theta, seeds, tag))
    return Evaluation(np.asarray(theta, dtype=float), tuple(outcomes))


@dataclass(frozen=True)
class ExperimentConfig:
    updates: int = 13
    base_seed: int = 0
    evaluation_episodes: int = 4  # 0: no evaluation (no learning curve, no safety check)
    safety_check: bool = True
    # also refuse a safe candidate whose evaluation J rises by more than worse_z standard
    # errors of the paired differences (see the module docstring); off: the earlier filter
    refuse_worse: bool = False
    worse_z: float = 1.0
    step: StepRule = StepRule()
    # theta's normalised coordinates (per vessel: theta_a is a force); the learner node takes
    # its vessel_file's (each worker's controller's theta_scale is checked to agree)
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES

    def __post_init__(self) -> None:
        if self.evaluation_episodes < 0:
            raise ValueError("evaluation_episodes: must be >= 0")
        if self.safety_check and self.evaluation_episodes == 0:
            raise ValueError("safety_check: needs evaluation_episodes >= 1")
        if self.refuse_worse and not self.safety_check:
            raise ValueError("refuse_worse: needs safety_check (it is part of the safe step)")
        if not (self.worse_z >= 0.0 and np.isfinite(self.worse_z)):
            raise ValueError("worse_z: must be a finite number >= 0")


@dataclass
class UpdateRecord:
    update_index: int
    estimator: str
    theta_before: FloatArray
    theta_after: FloatArray
    gradient_z: FloatArray
    standard_error: FloatArray | None
    batch_cost: float  # mean J of the batch's (perturbed / exploring) episodes
    batch_episodes: int
    proposed_step_z: FloatArray
    step_scale: float  # share of the proposed step taken: 1, 0.5, 0.25, ... or 0 (rejected)
    trust_region_active: bool
    safety: str  # "passed", "shortened: <why>", "rejected: <why>" or "off"
    evaluation: Evaluation | None  # of theta_after
    estimator_details: dict[str, Any]
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES  # the z of gradient_z and the step
    refused_unsafe: int = 0  # candidates of this update refused by the safety evaluation
    refused_worse: int = 0  # safe candidates refused for a rise of J above the noise

    @property
    def refusals(self) -> int:
        """Candidates this update refused (each refusal halves the step or rejects it)."""
        return self.refused_unsafe + self.refused_worse

    @property
    def accepted(self) -> bool:
        return self.step_scale > 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "update_index": self.update_index,
            "estimator": self.estimator,
            "theta_before": self.theta_before.tolist(),
            "theta_after": self.theta_after.tolist(),
            "gradient_z": self.gradient_z.tolist(),
            "gradient_z_norm": float(np.linalg.norm(self.gradient_z)),
            "standard_error": None if self.standard_error is None else self.standard_error.tolist(),
            "J_batch": self.batch_cost,
            "batch_episodes": self.batch_episodes,
            "proposed_step_z": self.proposed_step_z.tolist(),
            "step_scale": self.step_scale,
            "trust_region_active": self.trust_region_active,
            "accepted": self.accepted,
            "safety": self.safety,
            "refusals": self.refusals,
            "refused_unsafe": self.refused_unsafe,
            "refused_worse": self.refused_worse,
            "evaluation": None if self.evaluation is None else self.evaluation.to_dict(),
            "estimator_details": self.estimator_details,
        }


@dataclass(frozen=True)
class PairedChange:
    """J of a candidate against the current theta on the same seeds: the paired differences
    d_s = J_candidate(s) - J_current(s), their mean and standard error SD(d) / sqrt(n)."""

    mean: float
    standard_error: float  # 0 for a single seed (no spread to measure)
    n: int

    def worse(self, z: float) -> bool:
        """Whether J rose by more than z standard errors (any rise if the SE is 0)."""
        return self.mean > z * self.standard_error

    def text(self, z: float) -> str:
        return (
            f"J rose by {self.mean:.2f} (paired, n = {self.n}) > {z:g} SE {self.standard_error:.2f}"
        )


def paired_change(candidate: Evaluation, current: Evaluation) -> PairedChange:
    """The candidate's J change against ``current`` seed by seed (the same seeds in order)."""
    a = [o.spec.seed for o in candidate.outcomes]
    b = [o.spec.seed for o in current.outcomes]
    if a != b:
        raise ValueError(f"paired_change: the evaluations ran other seeds ({a} against {b})")
    d = np.asarray(candidate.costs, dtype=float) - np.asarray(current.costs, dtype=float)
    se = float(np.std(d, ddof=1) / np.sqrt(d.size)) if d.size > 1 else 0.0
    return PairedChange(float(np.mean(d)), se, int(d.size))


@dataclass(frozen=True, eq=False)
class SafeStep:
    """What :func:`safe_step` decided: theta after the step, the share of the step taken (0:
    rejected), the verdict, the taken theta's evaluation (None if rejected) and the refusals."""

    theta: FloatArray
    scale: float
    verdict: str
    evaluation: Evaluation | None
    refused_unsafe: int = 0
    refused_worse: int = 0


def safe_step(
    runner: EpisodeRunner,
    theta: FloatArray,
    dz: FloatArray,
    seeds: Sequence[int],
    backtracks: int,
    tag: str,
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    *,
    current: Evaluation | None = None,
    worse_z: float | None = None,
) -> SafeStep:
    """theta after the largest acceptable fraction of the step (1, 1/2, ... 1/2^backtracks):
    safe, and with ``worse_z`` given also not worse than ``current`` (the current theta's
    evaluation on the same seeds) by more than ``worse_z`` paired standard errors."""
    if worse_z is not None and current is None:
        raise ValueError("safe_step: worse_z needs the current theta's evaluation")
    reasons = []
    unsafe = worse = 0
    scale = 1.0
    for _ in range(backtracks + 1):
        candidate = coordinates.moved(theta, scale * dz)
        ev = evaluate(runner, candidate, seeds, f"{tag} candidate x{scale:g}")
        if not ev.safe:
            unsafe += 1
            reasons.append(f"x{scale:g}: {ev.violations()}")
        elif (
            worse_z is not None
            and current is not None
            and (change := paired_change(ev, current)).worse(worse_z)
        ):
            worse += 1
            reasons.append(f"x{scale:g}: {change.text(worse_z)}")
        else:
            verdict = "passed" if not reasons else "shortened: " + " | ".join(reasons)
            return SafeStep(candidate, scale, verdict, ev, unsafe, worse)
        scale /= 2
    return SafeStep(theta.copy(), 0.0, "rejected: " + " | ".join(reasons), None, unsafe, worse)


def run_update(
    runner: EpisodeRunner,
    estimator: GradientEstimator,
    theta: FloatArray,
    update_index: int,
    config: ExperimentConfig,
    eval_seeds: Sequence[int],
    previous_gradient: FloatArray | None = None,
    current: Evaluation | None = None,
) -> UpdateRecord:
    """One update (see the module docstring); ``current``: theta's own evaluation on
    ``eval_seeds`` (what ``refuse_worse`` compares with; evaluated here when None)."""
    theta = validate_theta(theta)
    coordinates = config.coordinates
    specs = estimator.plan(theta, update_index, config.base_seed, coordinates)
    outcomes = runner.run_many(specs)
    est = estimator.estimate(theta, specs, outcomes, coordinates)
    g = est.gradient
    if previous_gradient is not None and config.step.momentum > 0:
        g = config.step.momentum * previous_gradient + (1 - config.step.momentum) * g
    dz, clipped = config.step.step(g, coordinates, natural=est.natural)
    tag = f"u{update_index}"
    refused_unsafe = refused_worse = 0
    if config.safety_check:
        if not eval_seeds:
            raise ValueError("the safety check needs evaluation seeds")
        if config.refuse_worse and current is None:
            current = evaluate(runner, theta, eval_seeds, f"{tag} current evaluation")
        decided = safe_step(
            runner,
            theta,
            dz,
            eval_seeds,
            config.step.backtracks,
            tag,
            coordinates,
            current=current if config.refuse_worse else None,
            worse_z=config.worse_z if config.refuse_worse else None,
        )
        after, scale, verdict, ev = (
            decided.theta,
            decided.scale,
            decided.verdict,
            decided.evaluation,
        )
        refused_unsafe, refused_worse = decided.refused_unsafe, decided.refused_worse
    else:
        after, scale, verdict = coordinates.moved(theta, dz), 1.0, "off"
        ev = evaluate(runner, after, eval_seeds, f"{tag} evaluation") if eval_seeds else None
    return UpdateRecord(
        update_index=update_index,
        estimator=estimator.name,
        theta_before=theta,
        theta_after=after,
        gradient_z=g,
        standard_error=est.standard_error,
        batch_cost=est.batch_cost,
        batch_episodes=len(specs),
        proposed_step_z=dz,
        step_scale=scale,
        trust_region_active=clipped,
        safety=verdict,
        evaluation=ev,
        estimator_details=est.details,
        coordinates=coordinates,
        refused_unsafe=refused_unsafe,
        refused_worse=refused_worse,
    )


@dataclass
class ExperimentResult:
    theta_0: FloatArray
    initial_evaluation: Evaluation | None
    updates: list[UpdateRecord]

    @property
    def theta(self) -> FloatArray:
        return self.updates[-1].theta_after if self.updates else self.theta_0

    @property
    def refusals(self) -> int:
        """Candidates refused over the run (unsafe or, with ``refuse_worse``, worse)."""
        return sum(u.refusals for u in self.updates)

    def curve(self) -> list[float]:
        """Evaluation J of theta after each update (update 0 = theta_0; NaN: not evaluated)."""
        first = self.initial_evaluation
        out = [first.mean_cost if first is not None else float("nan")]
        for u in self.updates:
            out.append(u.evaluation.mean_cost if u.evaluation is not None else out[-1])
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "theta_0": self.theta_0.tolist(),
            "theta": self.theta.tolist(),
            "initial_evaluation": (
                None if self.initial_evaluation is None else self.initial_evaluation.to_dict()
            ),
            "curve": self.curve(),
            "refusals": self.refusals,
            "refusals_per_update": [u.refusals for u in self.updates],
            "updates": [u.to_dict() for u in self.updates],
        }


def run_experiment(
    runner: EpisodeRunner,
    estimator: GradientEstimator,
    theta_0: FloatArray,
    config: ExperimentConfig,
    on_update: Callable[[UpdateRecord], None] | None = None,
    *,
    first_update: int = 1,
    previous_gradient: FloatArray | None = None,
    evaluate_initial: bool = True,
    on_begin: Callable[[int, LearnerPhase], None] | None = None,
    on_initial: Callable[[Evaluation], None] | None = None,
) -> ExperimentResult:
    """Evaluate theta_0, then updates ``first_update`` .. ``config.updates`` (see the module
    docstring): the one driver of a learning run, ROS-free or in the learner node.

    A resumed run (the learner node after a restart) starts at ``first_update`` from the
    checkpoint's theta with its last gradient (``previous_gradient``, for momentum) and skips
    the initial evaluation (``evaluate_initial`` False). ``on_begin(update, phase)`` is
    called before the initial evaluation (update 0, "evaluating") and before each update's
    batch ("collecting"), ``on_initial`` with the initial evaluation, ``on_update`` with each
    update's record."""
    seeds = evaluation_seeds(config.base_seed, config.evaluation_episodes)
    theta = validate_theta(theta_0)
    initial = None
    if evaluate_initial and seeds:
        if on_begin is not None:
            on_begin(0, LearnerPhase.EVALUATING)
        initial = evaluate(runner, theta, seeds, "u0 evaluation")
        if on_initial is not None:
            on_initial(initial)
    result = ExperimentResult(theta, initial, [])
    previous = previous_gradient
    current = initial  # theta's evaluation on the evaluation seeds (refuse_worse's reference)
    for u in range(first_update, config.updates + 1):
        if on_begin is not None:
            on_begin(u, LearnerPhase.COLLECTING)
        rec = run_update(runner, estimator, theta, u, config, seeds, previous, current)
        result.updates.append(rec)
        previous = rec.gradient_z
        theta = rec.theta_after
        if rec.accepted:
            current = rec.evaluation
        if on_update is not None:
            on_update(rec)
    return result


def history_record(
    rec: UpdateRecord, episodes: Sequence[EpisodeRecord], learning_rate: float
) -> dict[str, Any]:
    """The learning history's entry of an update (checkpoint, summary, LearningUpdate): the
    record with the batch's J per episode, the gradient in theta's own units and the per-
    episode records (``episodes``: every episode the update ran, in order)."""
    out = rec.to_dict()
    batch = [e for e in episodes if not is_evaluation_tag(e.tag)]
    used = [e for e in batch if e.used]
    grad = rec.gradient_z / rec.coordinates.scale
    details = rec.estimator_details
    by_reason: Counter[str] = Counter()
    for e in used:
        by_reason.update(e.slots_excluded)
    unused = sum(e.transitions for e in batch if not e.used)
    if unused:
        by_reason["episode_excluded"] += unused
    out.update(
        J=[e.J for e in used],
        J_mean=rec.batch_cost,
        gradient=grad.tolist(),
        gradient_norm=float(np.linalg.norm(grad)),
        step=(rec.theta_after - rec.theta_before).tolist(),
        step_norm=float(np.linalg.norm(rec.theta_after - rec.theta_before)),
        learning_rate=float(learning_rate),
        episodes=[e.to_dict() for e in batch],
        evaluation_episodes=[e.to_dict() for e in episodes if is_evaluation_tag(e.tag)],
        episodes_used=len(used),
        episodes_excluded=[
            {"episode": e.episode, "exclusion": e.exclusion, "reason": e.excluded_reason}
            for e in episodes
            if not e.used
        ],
        transitions_used=sum(e.transitions for e in used),
        transitions_excluded=sum(sum(e.slots_excluded.values()) for e in used),
        transitions_excluded_by_reason=dict(by_reason),
        critic_condition=float(details.get("critic_condition", float("nan"))),
        advantage_condition=float(details.get("advantage_condition", float("nan"))),
    )
    return out


@dataclass(frozen=True, eq=False)
class HeldOutComparison:
    """theta_0 and a learned theta on the same held-out seeds, exploration off."""

    seeds: tuple[int, ...]
    before: Evaluation
    after: Evaluation

    @property
    def ratio(self) -> float:
        return self.after.mean_cost / self.before.mean_cost

    def to_dict(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "theta_0": self.before.to_dict(),
            "final": self.after.to_dict(),
            "ratio": self.ratio,
        }

    def text(self) -> str:
        def line(name: str, ev: Evaluation) -> str:
            docked = sum(o.docked for o in ev.outcomes)
            outside = sum(o.docking_steps_outside_s for o in ev.outcomes)
            return (
                f"  {name:<8} J {np.round(ev.costs, 1).tolist()} mean {ev.mean_cost:.1f}; "
                f"docked {docked}/{len(ev.outcomes)}, min clearance {ev.min_clearance:.3f} x "
                f"(r_n + r0), docking steps outside S {outside}, safe {ev.safe}"
            )

        return "\n".join(
            [
                f"held-out seeds {list(self.seeds)}:",
                line("theta_0", self.before),
                line("learned", self.after),
                f"  J(learned) / J(theta_0) = {self.ratio:.3f}",
            ]
        )


def heldout_comparison(
    runner: EpisodeRunner, theta_0: FloatArray, theta: FloatArray, base_seed: int, count: int
) -> HeldOutComparison:
    """Evaluate theta_0 and theta on ``count`` held-out seeds of ``base_seed`` (a stream that
    neither the training batches nor the per-update evaluation draw from)."""
    seeds = heldout_seeds(base_seed, count)
    before = evaluate(runner, theta_0, seeds, "held-out theta_0")
    after = evaluate(runner, theta, seeds, "held-out learned")
    return HeldOutComparison(seeds, before, after)
