"""Baselines of the learning study (asv_learner.study) at the learner's episode budget.

Every baseline spends its budget on exploration-free evaluations of candidate thetas on the
replicate's evaluation seeds (the seeds the learner's safety check and learning curve use),
theta_0 first; the run's result is the best *safe* candidate by mean evaluation J (safe as in
the learner's safety check: docked, clear of every r_n + r0, inside S while docking). A
candidate costs ``evaluation_episodes`` episodes; the budget is spent exactly when it is a
multiple of that, the remainder (fewer episodes than one evaluation) is left unused.

- :func:`theta_g_line`: theta_g alone (the rest at theta_0) on an even grid over
  ``StudyConfig.line_range`` with as many points as the budget pays for;
- :func:`random_search`: a (1+1) random search in theta's normalised coordinates: a proposal
  z_best + dz, dz ~ N(0, sigma^2 / n I) (E||dz||^2 = sigma^2, sigma = ``random_sigma``, the
  learner's trust region by default), taken when it is safe and lowers the evaluation J;
- :func:`cma_es`: CMA-ES (the ``cma`` package) in the normalised coordinates from z = 0 with
  sigma_0 = ``cma_sigma``, theta's box as bounds; an unsafe candidate's fitness is its J plus
  J(theta_0) (never taken as the result); the last generation is cut to the budget.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from asv_learner.experiment import Evaluation, evaluate
from asv_mpc_controller.theta import THETA, THETA_LOWER, THETA_UPPER

if TYPE_CHECKING:
    from asv_learner.study import MethodContext, MethodResult, RecordingRunner

FloatArray = NDArray[np.float64]
G = THETA.labels().index("theta_g")
RANDOM_STREAM = 0x5EA4C4  # SeedSequence([base_seed, stream]) of the random search's draws
CMA_STREAM = 0xC3A  # ... of CMA-ES's seed


class _Search:
    """The evaluations of one baseline run: the best safe one so far and a log."""

    def __init__(self, runner: RecordingRunner, ctx: MethodContext) -> None:
        self.runner, self.ctx = runner, ctx
        self.seeds = ctx.evaluation_seeds
        self.best: Evaluation | None = None
        self.log: list[dict[str, Any]] = []

    @property
    def affordable(self) -> int:
        """Candidates the remaining budget pays for."""
        return self.runner.remaining // len(self.seeds)

    def evaluate(self, theta: FloatArray, tag: str) -> Evaluation:
        ev = evaluate(self.runner, theta, self.seeds, tag)
        if ev.safe and (self.best is None or ev.mean_cost < self.best.mean_cost):
            self.best = ev
        self.log.append({"tag": tag, "J": ev.mean_cost, "safe": ev.safe})
        return ev

    def result(self, theta_0: FloatArray, **details: Any) -> MethodResult:
        from asv_learner.study import MethodResult

        theta = theta_0 if self.best is None else self.best.theta
        return MethodResult(
            np.asarray(theta, dtype=float).copy(),
            {
                "candidates": len(self.log),
                "best_J_evaluation": None if self.best is None else self.best.mean_cost,
                "refusals": sum(not e["safe"] for e in self.log),
                "evaluations": self.log,
                **details,
            },
        )


def theta_g_line(runner: RecordingRunner, theta_0: FloatArray, ctx: MethodContext) -> MethodResult:
    search = _Search(runner, ctx)
    search.evaluate(theta_0, "line theta_0 evaluation")
    lo, hi = ctx.study.line_range
    values = np.linspace(lo, hi, search.affordable)
    for v in values:
        theta = theta_0.copy()
        theta[G] = float(np.clip(v, THETA_LOWER[G], THETA_UPPER[G]))
        search.evaluate(theta, f"line candidate theta_g {v:.4f}")
    return search.result(theta_0, grid=[float(v) for v in values])


def random_search(runner: RecordingRunner, theta_0: FloatArray, ctx: MethodContext) -> MethodResult:
    search = _Search(runner, ctx)
    coords = ctx.coordinates
    rng = np.random.default_rng(np.random.SeedSequence([ctx.base_seed, RANDOM_STREAM]))
    first = search.evaluate(theta_0, "random theta_0 evaluation")
    best_theta, best_j = theta_0.copy(), first.mean_cost if first.safe else np.inf
    sigma = ctx.study.random_sigma / np.sqrt(THETA.size)
    taken = 0
    k = 0
    while search.affordable > 0:
        k += 1
        candidate = coords.moved(best_theta, sigma * rng.standard_normal(THETA.size))
        ev = search.evaluate(candidate, f"random candidate {k}")
        if ev.safe and ev.mean_cost < best_j:
            best_theta, best_j, taken = candidate, ev.mean_cost, taken + 1
    return search.result(theta_0, taken=taken)


def cma_es(runner: RecordingRunner, theta_0: FloatArray, ctx: MethodContext) -> MethodResult:
    import cma

    search = _Search(runner, ctx)
    coords = ctx.coordinates
    first = search.evaluate(theta_0, "cma theta_0 evaluation")
    penalty = abs(first.mean_cost)
    z0 = coords.to_normalized(theta_0)
    seed = int(np.random.SeedSequence([ctx.base_seed, CMA_STREAM]).generate_state(1)[0])
    es = cma.CMAEvolutionStrategy(
        z0.tolist(),
        ctx.study.cma_sigma,
        {
            "seed": seed % (2**30) + 1,
            "bounds": [
                coords.to_normalized(THETA_LOWER).tolist(),
                coords.to_normalized(THETA_UPPER).tolist(),
            ],
            "verbose": -9,
        },
    )
    generations = 0
    while search.affordable > 0:
        xs = es.ask()
        n = min(len(xs), search.affordable)
        fitness = []
        for i, z in enumerate(xs[:n]):
            ev = search.evaluate(
                coords.from_normalized(np.asarray(z)), f"cma g{generations + 1} candidate {i}"
            )
            fitness.append(ev.mean_cost + (0.0 if ev.safe else penalty))
        if n < len(xs):  # the budget's last, cut generation: evaluated, not told
            break
        es.tell(xs, fitness)
        generations += 1
    return search.result(theta_0, generations=generations, popsize=int(es.popsize))


METHODS: dict[str, Callable[[RecordingRunner, FloatArray, MethodContext], MethodResult]] = {
    "theta_g_line": theta_g_line,
    "random_search": random_search,
    "cma_es": cma_es,
}

__all__ = ["METHODS", "cma_es", "random_search", "theta_g_line"]
