"""The safe step's second refusal (ExperimentConfig.refuse_worse): a safe candidate whose
evaluation J rises by more than ``worse_z`` paired standard errors is refused, a better one (or
one whose rise is inside the noise) is taken; refusals are counted per update and per run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_learner.estimators import ParameterSpaceEstimator
from asv_learner.experiment import (
    ExperimentConfig,
    StepRule,
    evaluate,
    evaluation_seeds,
    paired_change,
    run_experiment,
    safe_step,
)
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_mpc_controller.theta import THETA, THETA_0, ThetaCoordinates

N = THETA.size
G = THETA.labels().index("theta_g")
COORDS = ThetaCoordinates()
SEEDS = (11, 12, 13, 14, 15, 16)


class NoisyBowl:
    """J = 500 + slope * z_g + level(seed) + noise * e(theta, seed): a seed level that pairing
    cancels and a theta-by-seed interaction of known size (e = +-1, alternating by seed and
    flipping with the sign of z_g, so the paired SD over an even number of seeds is exact)."""

    def __init__(self, slope: float, noise: float) -> None:
        self.slope, self.noise = slope, noise
        self.runs = 0

    def cost(self, theta: tuple[float, ...], seed: int) -> float:
        z_g = float(COORDS.to_normalized(np.asarray(theta))[G])
        e = (1.0 if seed % 2 else -1.0) * (1.0 if z_g > 0 else -1.0 if z_g < 0 else 0.0)
        return 500.0 + self.slope * z_g + 40.0 * (seed % 5) + self.noise * e

    def run_many(self, specs: list[EpisodeSpec]) -> list[EpisodeOutcome]:
        self.runs += len(specs)
        return [
            EpisodeOutcome(
                spec=s,
                cost=self.cost(s.theta, s.seed),
                steps=100,
                docked=True,
                truncated=False,
                min_clearance=1.5,
                docking_steps_outside_s=0,
                solver_failures=0,
                cost_terms={},
                docking_steps=10,
                wall_time=0.0,
            )
            for s in specs
        ]


def _dz(z_g: float) -> np.ndarray:
    dz = np.zeros(N)
    dz[G] = z_g
    return dz


def test_paired_change__mean_and_standard_error_exact() -> None:
    runner = NoisyBowl(slope=10.0, noise=3.0)
    current = evaluate(runner, THETA_0, SEEDS, "current")
    cand = evaluate(runner, COORDS.moved(THETA_0, _dz(0.5)), SEEDS, "candidate")
    change = paired_change(cand, current)
    # d_s = 10 * 0.5 +- 3 alternating over 6 seeds: mean 5, SD 3 sqrt(6/5), SE that / sqrt(6)
    assert change.mean == pytest.approx(5.0, abs=1e-9)
    assert change.standard_error == pytest.approx(3.0 * math.sqrt(6 / 5) / math.sqrt(6), abs=1e-9)
    with pytest.raises(ValueError, match="other seeds"):
        paired_change(cand, evaluate(runner, THETA_0, SEEDS[:-1], "current"))


@pytest.mark.parametrize(
    ("slope", "worse_z", "scale", "refused"),
    [
        # SE of the paired differences 3 sqrt(6/5) / sqrt(6) = 1.342 for every candidate
        (20.0, 1.0, 0.0, 3),  # rises 10, 5, 2.5 > 1.342: refused at x1, x0.5, x0.25
        (10.0, 1.0, 0.25, 2),  # rises 5, 2.5 refused; 1.25 < 1.342 at x0.25: taken
        (-10.0, 1.0, 1.0, 0),  # J falls: taken at once
        (2.0, 1.0, 1.0, 0),  # rise 1 < 1 SE: inside the noise, taken
        (10.0, 5.0, 1.0, 0),  # rise 5 < 5 SE (6.7): a laxer z takes it
    ],
)
def test_safe_step__refuses_a_worse_candidate_and_takes_a_better_one(
    slope: float, worse_z: float, scale: float, refused: int
) -> None:
    runner = NoisyBowl(slope=slope, noise=3.0)
    current = evaluate(runner, THETA_0, SEEDS, "current")
    out = safe_step(
        runner, THETA_0, _dz(0.5), SEEDS, 2, "u1", COORDS, current=current, worse_z=worse_z
    )
    assert out.refused_unsafe == 0 and out.refused_worse == refused and out.scale == scale
    if scale == 1.0:
        assert out.verdict == "passed"
    elif scale == 0.0:
        assert out.verdict.startswith(f"rejected: x1: J rose by {slope / 2:.2f}")
        assert np.array_equal(out.theta, THETA_0) and out.evaluation is None
    else:
        assert out.verdict.startswith("shortened: x1: J rose by")
        assert paired_change(out.evaluation, current).mean == pytest.approx(slope * 0.5 * scale)
    # the earlier filter (safety only) takes every safe candidate
    old = safe_step(runner, THETA_0, _dz(0.5), SEEDS, 2, "u1", COORDS)
    assert old.scale == 1.0 and old.refused_worse == 0


def test_safe_step__a_worse_full_step_is_shortened_when_half_of_it_is_better() -> None:
    class Valley(NoisyBowl):
        def cost(self, theta: tuple[float, ...], seed: int) -> float:
            z_g = float(COORDS.to_normalized(np.asarray(theta))[G])
            return 500.0 + 100.0 * (z_g - 0.2) ** 2 + 40.0 * (seed % 5) + 0.01 * (seed % 2)

    runner = Valley(0.0, 0.0)
    current = evaluate(runner, THETA_0, SEEDS, "current")
    out = safe_step(runner, THETA_0, _dz(0.5), SEEDS, 2, "u1", COORDS, current=current, worse_z=1)
    assert out.scale == 0.5 and out.verdict.startswith("shortened: x1: J rose")
    assert (out.refused_unsafe, out.refused_worse) == (0, 1)


def test_experiment__refusals_counted_per_update_and_run_and_the_option_is_validated() -> None:
    runner = NoisyBowl(slope=10.0, noise=3.0)  # every step along +z_g is worse
    config = ExperimentConfig(
        updates=3,
        base_seed=2,
        evaluation_episodes=4,
        refuse_worse=True,
        worse_z=1.0,
        step=StepRule(learning_rate=1.0, trust_region=0.5, backtracks=1),
    )

    class Uphill(ParameterSpaceEstimator):  # an estimate pointing uphill (a wrong sign)
        def estimate(self, theta, specs, outcomes, coordinates=COORDS):  # type: ignore[override]
            est = super().estimate(theta, specs, outcomes, coordinates)
            return type(est)(-_dz(1.0), None, est.batch_cost, {}, coordinates)

    res = run_experiment(runner, Uphill(pairs=2, sigma=0.1), THETA_0, config)
    assert [u.refusals for u in res.updates] == [2, 2, 2]
    assert all(u.refused_worse == 2 and not u.accepted for u in res.updates)
    assert res.refusals == 6 and res.to_dict()["refusals_per_update"] == [2, 2, 2]
    assert res.updates[0].to_dict()["refused_worse"] == 2
    assert np.array_equal(res.theta, THETA_0)
    # the initial evaluation is the reference: no extra evaluation of the current theta
    assert runner.runs == 4 + 3 * (4 + 2 * 4)
    assert evaluation_seeds(2, 4) == tuple(o.spec.seed for o in res.initial_evaluation.outcomes)
    with pytest.raises(ValueError, match="refuse_worse"):
        ExperimentConfig(safety_check=False, evaluation_episodes=1, refuse_worse=True)
    with pytest.raises(ValueError, match="worse_z"):
        ExperimentConfig(worse_z=-1.0)
