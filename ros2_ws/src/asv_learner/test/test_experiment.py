"""The experiment driver on an analytic J: steps go downhill, unsafe candidates are shortened
or rejected, the learning curve is the exploration-free evaluation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from asv_learner.estimators import GradientEstimate, ParameterSpaceEstimator
from asv_learner.experiment import (
    ExperimentConfig,
    StepRule,
    evaluation_seeds,
    heldout_seeds,
    run_experiment,
)
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_mpc_controller.theta import THETA, THETA_0, ThetaCoordinates, theta_scale, to_normalized

N = THETA.size
G = THETA.labels().index("theta_g")


class BowlRunner:
    """J = 500 + 50 ||z - z*||^2 (+ a seed level); a theta with z_g above ``unsafe_above``
    brings the vessel inside an obstacle's r_n + r0."""

    def __init__(
        self,
        target: np.ndarray,
        unsafe_above: float = np.inf,
        coordinates: ThetaCoordinates | None = None,
    ) -> None:
        self.target, self.unsafe_above = target, unsafe_above
        self.coordinates = coordinates or ThetaCoordinates()
        self.specs: list[EpisodeSpec] = []

    def run_many(self, specs: list[EpisodeSpec]) -> list[EpisodeOutcome]:
        self.specs += specs
        out = []
        for s in specs:
            z = self.coordinates.to_normalized(np.asarray(s.theta))
            clearance = 0.9 if z[G] > self.unsafe_above else 1.2
            out.append(
                EpisodeOutcome(
                    spec=s,
                    cost=500.0 + 50.0 * float(np.sum((z - self.target) ** 2)) + s.seed % 7,
                    steps=200,
                    docked=True,
                    truncated=False,
                    min_clearance=clearance,
                    docking_steps_outside_s=0,
                    solver_failures=0,
                    cost_terms={"singularity": 0.0},
                    docking_steps=50,
                    wall_time=0.0,
                )
            )
        return out


def _config(**step) -> ExperimentConfig:
    rule = {"learning_rate": 0.01, "trust_region": 0.2, "backtracks": 2, **step}
    return ExperimentConfig(updates=6, base_seed=3, evaluation_episodes=3, step=StepRule(**rule))


def test_experiment__descends_and_the_curve_is_the_evaluation() -> None:
    target = np.zeros(N)
    target[G] = 1.0
    runner = BowlRunner(target)
    res = run_experiment(runner, ParameterSpaceEstimator(pairs=N, sigma=0.2), THETA_0, _config())
    curve = res.curve()
    assert len(curve) == 7 and curve[-1] < curve[0] - 40
    assert all(u.accepted and u.safety == "passed" for u in res.updates)
    assert to_normalized(res.theta)[G] > 0.8
    eval_seeds = set(evaluation_seeds(3, 3))
    train = {s.seed for s in runner.specs if "candidate" not in s.tag and "evaluation" not in s.tag}
    assert train and not train & eval_seeds  # training never runs an evaluation seed
    assert not set(heldout_seeds(3, 8)) & (train | eval_seeds)
    rec = res.updates[0].to_dict()
    assert rec["evaluation"]["J_mean"] == pytest.approx(curve[1])
    assert np.linalg.norm(rec["proposed_step_z"]) <= 0.2 + 1e-12


def test_experiment__paper_step_rule__steps_minus_alpha_grad_theta_in_thetas_units() -> None:
    """step_rule paper in the loop: theta_after - theta_before = -alpha dJ/dtheta (eq. update
    theta, theta's units), no trust region, and it descends."""
    target = np.zeros(N)
    target[:2] = 1.0  # theta_l (scale 0.55): dz = -alpha 100 (z - 1) / 0.55^2 per update
    config = _config(learning_rate=1e-3, rule="paper")
    res = run_experiment(
        BowlRunner(target), ParameterSpaceEstimator(pairs=N, sigma=0.2), THETA_0, config
    )
    assert res.curve()[-1] < res.curve()[0] - 40
    for u in res.updates:
        assert u.accepted and not u.trust_region_active
        grad_theta = u.gradient_z / u.coordinates.scale
        expected = u.step_scale * -1e-3 * grad_theta
        np.testing.assert_allclose(u.theta_after - u.theta_before, expected, atol=1e-12)
    assert max(np.linalg.norm(u.proposed_step_z) for u in res.updates) > 0.2  # no radius


class NaturalEstimator:
    """A fixed natural gradient w_z (GradientEstimate.natural), one evaluation-free batch."""

    name = "natural_stub"

    def __init__(self, w_z: np.ndarray) -> None:
        self.w_z = w_z

    def plan(self, theta, update_index, base_seed, coordinates=None) -> list[EpisodeSpec]:
        return [EpisodeSpec(tuple(float(v) for v in theta), 1, tag=f"u{update_index} batch")]

    def estimate(self, theta, specs, outcomes, coordinates=None) -> GradientEstimate:
        return GradientEstimate(self.w_z.copy(), None, outcomes[0].cost, natural=True)


def test_experiment__a_natural_estimate_steps_along_scale_w_with_the_paper_rule() -> None:
    w_z = np.linspace(-1.0, 1.0, N)
    rule = StepRule(learning_rate=0.01, rule="paper")
    config = ExperimentConfig(updates=1, evaluation_episodes=1, step=rule)
    res = run_experiment(BowlRunner(np.zeros(N)), NaturalEstimator(w_z), THETA_0, config)
    u = res.updates[0]
    assert u.accepted  # w in theta's units is scale * w_z, so the step in z is -alpha w_z
    np.testing.assert_allclose(u.proposed_step_z, -0.01 * w_z, rtol=1e-12, atol=1e-18)


def test_experiment__an_unsafe_candidate_is_shortened_then_rejected() -> None:
    target = np.zeros(N)
    target[G] = 3.0  # downhill is towards the unsafe side
    runner = BowlRunner(target, unsafe_above=0.3)
    res = run_experiment(runner, ParameterSpaceEstimator(pairs=N, sigma=0.2), THETA_0, _config())
    z_g = [to_normalized(u.theta_after)[G] for u in res.updates]
    assert max(z_g) <= 0.3  # no unsafe theta was ever taken
    shortened = [u for u in res.updates if u.safety.startswith("shortened")]
    rejected = [u for u in res.updates if u.safety.startswith("rejected")]
    assert shortened and rejected
    for u in rejected:
        assert u.step_scale == 0.0 and np.array_equal(u.theta_after, u.theta_before)
        assert "clearance 0.900" in u.safety and u.evaluation is None
    for u in shortened:
        assert 0.0 < u.step_scale < 1.0 and u.evaluation is not None and u.evaluation.safe


def test_experiment__resumed_run_equals_the_uninterrupted_one_and_hooks_come_in_order() -> None:
    """A run stopped after update 3 and resumed from its theta, index and last gradient (as
    the learner node resumes from its checkpoint) gives the uninterrupted run's updates 4-6
    exactly, with momentum carried over; the hooks see every phase in order."""
    target = np.zeros(N)
    target[G] = 1.0
    config = _config(momentum=0.5)
    estimator = ParameterSpaceEstimator(pairs=N, sigma=0.2)
    calls: list[tuple] = []
    whole = run_experiment(
        BowlRunner(target),
        estimator,
        THETA_0,
        config,
        lambda rec: calls.append(("update", rec.update_index)),
        on_begin=lambda u, phase: calls.append((phase, u)),
        on_initial=lambda ev: calls.append(("initial", len(ev.outcomes))),
    )
    assert calls == [("evaluating", 0), ("initial", 3)] + [
        c for u in range(1, 7) for c in (("collecting", u), ("update", u))
    ]
    stopped = whole.updates[2]
    resumed = run_experiment(
        BowlRunner(target),
        estimator,
        stopped.theta_after,
        config,
        first_update=4,
        previous_gradient=stopped.gradient_z,
        evaluate_initial=False,
    )
    assert resumed.initial_evaluation is None and len(resumed.updates) == 3
    for again, first in zip(resumed.updates, whole.updates[3:], strict=True):
        assert again.update_index == first.update_index
        np.testing.assert_array_equal(again.theta_after, first.theta_after)
        np.testing.assert_array_equal(again.gradient_z, first.gradient_z)
    # without the last gradient, momentum starts afresh: update 4 differs
    fresh = run_experiment(
        BowlRunner(target), estimator, stopped.theta_after, config, first_update=4,
        evaluate_initial=False,
    )  # fmt: skip
    assert not np.array_equal(fresh.updates[0].gradient_z, whole.updates[3].gradient_z)


def test_step_rule__trust_region_and_validation() -> None:
    rule = StepRule(learning_rate=1.0, trust_region=0.1)
    dz, clipped = rule.step(np.full(N, 5.0), ThetaCoordinates())
    assert clipped and np.linalg.norm(dz) == pytest.approx(0.1) and np.all(dz < 0)
    dz, clipped = rule.step(np.full(N, 1e-4), ThetaCoordinates())
    assert not clipped and np.allclose(dz, -1e-4)
    for bad in (
        {"learning_rate": 0.0},
        {"trust_region": -1.0},
        {"momentum": 1.0},
        {"backtracks": -1},
    ):
        with pytest.raises(ValueError):
            StepRule(**bad)


def test_experiment__steps_in_the_vessels_coordinates() -> None:
    # CyberShip II's coordinates: the bowl's minimum at z_a = 1 is theta_a = 0.05 N, and the
    # run gets there in theta_a's own units (the default's 5 N scale would overshoot 100 x)
    cs2 = ThetaCoordinates(theta_scale(2.0, 0.5))
    a0 = THETA.slices()["theta_a"].start
    target = np.zeros(N)
    target[a0] = 1.0
    runner = BowlRunner(target, coordinates=cs2)
    config = dataclasses.replace(_config(), coordinates=cs2)
    res = run_experiment(runner, ParameterSpaceEstimator(pairs=N, sigma=0.2), THETA_0, config)
    assert res.curve()[-1] < res.curve()[0] - 20
    assert all(u.coordinates == cs2 for u in res.updates)
    moved = res.theta[a0] - THETA_0[a0]
    assert 0.02 < moved < 0.06  # newtons: most of the way to 0.05 N
    offsets = np.array([s.theta for s in runner.specs])[:, a0] - THETA_0[a0]
    assert np.max(np.abs(offsets)) < 0.2 * np.sqrt(N) * 0.05 + 0.06
