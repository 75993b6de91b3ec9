"""Finite-difference truth and the parameter-space estimator against analytic gradients.

The episodes are replaced by a runner whose J is a known function of theta (plus a per-seed
level that common random numbers must cancel), so every figure has an exact answer.
"""

from __future__ import annotations

import numpy as np
import pytest

from asv_learner.estimators import (
    DEFAULT_ALLOCATION,
    FiniteDifferenceEstimator,
    LstdDpgEstimator,
    ParameterSpaceEstimator,
    allocate_pairs,
    orthogonal_directions,
)
from asv_learner.gradient_truth import (
    FiniteDifferenceGradient,
    agreement,
    finite_difference_gradient,
    merge,
)
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_mpc_controller.theta import (
    THETA,
    THETA_0,
    THETA_LOWER,
    THETA_SCALE,
    ThetaCoordinates,
    from_normalized,
    theta_scale,
    to_normalized,
)

N = THETA.size


class AnalyticRunner:
    """J(theta, seed) = q(z) + a per-seed level, z = normalised theta: a known dJ/dz."""

    def __init__(
        self, a: np.ndarray, b: np.ndarray, coordinates: ThetaCoordinates | None = None
    ) -> None:
        self.a, self.b = a, b  # q(z) = b.z + 0.5 z^T diag(a) z
        self.coordinates = coordinates or ThetaCoordinates()
        self.calls = 0

    def value(self, theta: tuple[float, ...]) -> float:
        z = self.coordinates.to_normalized(np.asarray(theta))
        return float(self.b @ z + 0.5 * z @ (self.a * z))

    def grad_z(self, theta: np.ndarray) -> np.ndarray:
        return self.b + self.a * self.coordinates.to_normalized(theta)

    def run_many(self, specs: list[EpisodeSpec]) -> list[EpisodeOutcome]:
        self.calls += len(specs)
        return [
            EpisodeOutcome(
                spec=s,
                cost=self.value(s.theta) + 100.0 * (s.seed % 1000),
                steps=100,
                docked=True,
                truncated=False,
                min_clearance=1.2,
                docking_steps_outside_s=0,
                solver_failures=0,
                cost_terms={"singularity": 0.0},
                docking_steps=10,
                wall_time=0.0,
            )
            for s in specs
        ]


@pytest.fixture
def runner() -> AnalyticRunner:
    rng = np.random.default_rng(0)
    return AnalyticRunner(rng.uniform(0.0, 5.0, N), rng.normal(0.0, 10.0, N))


def test_normalized_coordinates__round_trip_and_theta_0_is_the_origin() -> None:
    assert np.allclose(to_normalized(THETA_0), 0.0)
    z = np.linspace(-1.0, 1.0, N)
    assert np.allclose(to_normalized(from_normalized(z)), z)
    assert np.all(THETA_SCALE > 0)


def test_finite_difference__equals_the_analytic_gradient_of_a_quadratic(runner) -> None:
    theta = from_normalized(np.full(N, 0.1))
    fd = finite_difference_gradient(runner, theta, seeds=[0, 1, 2], step=0.2)
    # central differences are exact on a quadratic; the seed level cancels (common numbers)
    assert np.allclose(fd.gradient, runner.grad_z(theta), rtol=1e-9, atol=1e-9)
    assert np.allclose(fd.standard_error, 0.0, atol=1e-9)
    assert runner.calls == 3 * (1 + 2 * N)
    assert np.allclose(fd.center_costs, [runner.value(tuple(theta)) + 100.0 * s for s in range(3)])
    back = FiniteDifferenceGradient.from_dict(fd.to_dict())
    assert np.array_equal(back.gradient, fd.gradient)


def test_finite_difference__one_sided_at_a_bound_divides_by_the_actual_distance(runner) -> None:
    theta = THETA_0.copy()
    i = THETA.labels().index("theta_g")
    theta[i] = 0.0  # on the lower bound: only the upper side can move
    fd = finite_difference_gradient(runner, theta, seeds=[0], step=0.2)
    h = 0.2
    z0 = to_normalized(theta)[i]
    expected = runner.b[i] + runner.a[i] * (z0 + h / 2)  # forward difference over [z0, z0 + h]
    assert fd.gradient[i] == pytest.approx(expected, rel=1e-9)


def test_agreement__cosine_signs_and_norm_ratio() -> None:
    g = np.zeros(N)
    g[:3] = [10.0, -5.0, 1.0]
    per_seed = np.vstack([g + d for d in (-0.1, 0.1)])
    per_seed[:, 2] = [-3.0, 5.0]  # entry 2: not significant
    truth = FiniteDifferenceGradient(THETA_0, 0.2, (0, 1), per_seed, np.zeros(2), 1.0)
    assert truth.significant[:3].tolist() == [True, True, False]
    same = agreement(truth.gradient, truth)
    assert same.cosine == pytest.approx(1.0)
    assert same.sign_agreement == 1.0 and same.norm_ratio == pytest.approx(1.0)
    flipped = g.copy()
    flipped[1] *= -1
    a = agreement(2 * flipped, truth)
    assert a.wrong_sign == (THETA.labels()[1],)
    assert a.sign_agreement == 0.5
    assert a.norm_ratio == pytest.approx(2.0)  # same magnitudes, one sign flipped
    assert agreement(-truth.gradient, truth).cosine == pytest.approx(-1.0)


def test_orthogonal_directions__identity_second_moment_and_orthogonal_blocks() -> None:
    rng = np.random.default_rng(1)
    d = orthogonal_directions(N, N, rng)
    assert np.allclose(d @ d.T, N * np.eye(N), atol=1e-9)  # orthogonal, norm sqrt(n)
    assert np.allclose(d.T @ d / N, np.eye(N), atol=1e-9)
    many = orthogonal_directions(3 * N + 2, N, rng)
    assert many.shape == (3 * N + 2, N)
    assert np.allclose(many[:N] @ many[:N].T, N * np.eye(N), atol=1e-9)


def test_parameter_space__exact_on_a_linear_J_with_a_full_set_of_directions() -> None:
    b = np.random.default_rng(2).normal(0.0, 10.0, N)
    runner = AnalyticRunner(np.zeros(N), b)
    est = ParameterSpaceEstimator(pairs=N, sigma=0.1)
    theta = from_normalized(np.full(N, 0.3))  # away from every bound: no clipping
    specs = est.plan(theta, update_index=1, base_seed=5)
    assert len(specs) == 2 * N
    # a pair shares its seed (common random numbers); pairs use different seeds
    assert all(specs[2 * p].seed == specs[2 * p + 1].seed for p in range(N))
    assert len({specs[2 * p].seed for p in range(N)}) == N
    g = est.estimate(theta, specs, runner.run_many(specs))
    assert np.allclose(g.gradient, b, rtol=1e-9, atol=1e-9)
    assert np.allclose(g.gradient_theta, b / THETA_SCALE)


def test_estimators__perturb_and_measure_in_the_given_vessels_coordinates() -> None:
    # CyberShip II's scale (2 N azimuths, 0.5 m lever arm): theta_a's unit is 0.05 N, not 5 N
    cs2 = ThetaCoordinates(theta_scale(2.0, 0.5))
    a_entries = THETA.slices()["theta_a"]
    b = np.random.default_rng(4).normal(0.0, 10.0, N)
    runner = AnalyticRunner(np.zeros(N), b, cs2)
    theta = cs2.from_normalized(np.full(N, 0.3))
    ps = ParameterSpaceEstimator(pairs=N, sigma=0.1)
    specs = ps.plan(theta, 1, 5, cs2)
    offsets = np.array([s.theta for s in specs]) - theta
    assert np.max(np.abs(offsets[:, a_entries])) <= 0.1 * np.sqrt(N) * 0.05 + 1e-12
    g = ps.estimate(theta, specs, runner.run_many(specs), cs2)
    np.testing.assert_allclose(g.gradient, b, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(g.gradient_theta, b / cs2.scale, rtol=1e-9)
    fd = FiniteDifferenceEstimator(pairs=N)
    specs = fd.plan(theta, 1, 5, cs2)
    g = fd.estimate(theta, specs, runner.run_many(specs), cs2)
    np.testing.assert_allclose(g.gradient, b, rtol=1e-9, atol=1e-9)
    truth = finite_difference_gradient(runner, theta, [0, 1], 0.2, cs2)
    np.testing.assert_allclose(truth.gradient, b, rtol=1e-9, atol=1e-9)
    # the same batch read in the default vessel's coordinates is another (wrong) gradient
    wrong = fd.estimate(theta, specs, runner.run_many(specs))
    assert not np.allclose(wrong.gradient, b)


def test_parameter_space__unbiased_on_a_quadratic_with_few_directions(runner) -> None:
    theta = from_normalized(np.full(N, 0.3))
    est = ParameterSpaceEstimator(pairs=4, sigma=0.2)
    estimates = []
    for base in range(300):
        specs = est.plan(theta, 1, base)
        estimates.append(est.estimate(theta, specs, runner.run_many(specs)).gradient)
    mean = np.mean(estimates, axis=0)
    # antithetic pairs are exact on the quadratic's even part: only the random projection
    # of few directions makes single estimates scatter; their mean converges to the gradient
    assert np.linalg.norm(mean - runner.grad_z(theta)) < 0.1 * np.linalg.norm(runner.grad_z(theta))
    assert np.mean([agreement(e, _exact(runner, theta)).cosine for e in estimates]) > 0.35


def _exact(runner: AnalyticRunner, theta: np.ndarray) -> FiniteDifferenceGradient:
    g = runner.grad_z(theta)
    return FiniteDifferenceGradient(theta, 0.2, (0, 1), np.vstack([g, g]), np.zeros(2), 1.0)


def test_parameter_space__rejects_wrong_batches(runner) -> None:
    est = ParameterSpaceEstimator(pairs=2)
    specs = est.plan(THETA_0, 1, 0)
    with pytest.raises(ValueError, match="expected 4 outcomes"):
        est.estimate(THETA_0, specs, runner.run_many(specs[:3]))
    with pytest.raises(ValueError):
        ParameterSpaceEstimator(pairs=0)
    with pytest.raises(ValueError):
        ParameterSpaceEstimator(sigma=0.0)


def test_allocate_pairs__one_each_then_where_the_spread_is() -> None:
    assert allocate_pairs(N, DEFAULT_ALLOCATION).tolist() == [1] * N
    n = allocate_pairs(24, DEFAULT_ALLOCATION)
    assert n.sum() == 24 and n.tolist() == [8, 4] + [1] * (N - 2)  # theta_l's spread
    assert allocate_pairs(2 * N, [1.0] * N).tolist() == [2] * N  # equal weights: equal shares
    # Neyman's optimum for two entries with spreads 3:1 and 40 pairs: 30 and 10
    weights = [3.0, 1.0] + [1e-6] * (N - 2)
    assert allocate_pairs(40 + N - 2, weights).tolist()[:2] == [30, 10]
    with pytest.raises(ValueError, match="must be >= 14"):
        allocate_pairs(N - 1, DEFAULT_ALLOCATION)
    with pytest.raises(ValueError, match="14 weights > 0"):
        allocate_pairs(N, [1.0] * (N - 1))
    with pytest.raises(ValueError, match="14 weights > 0"):
        allocate_pairs(N, [0.0] + [1.0] * (N - 1))


def test_finite_difference__exact_on_a_quadratic_and_the_seed_level_cancels(runner) -> None:
    """Central differences are exact on a quadratic; each pair shares its seed, so the
    per-seed level (100 x seed) cancels; every pair has a seed of its own."""
    theta = from_normalized(np.full(N, 0.3))
    est = FiniteDifferenceEstimator(pairs=20, step=0.2)
    specs = est.plan(theta, update_index=1, base_seed=7)
    assert len(specs) == 40
    assert all(specs[2 * p].seed == specs[2 * p + 1].seed for p in range(20))
    assert len({specs[2 * p].seed for p in range(20)}) == 20
    offsets = [to_normalized(np.asarray(s.theta)) - 0.3 for s in specs]
    assert all(np.count_nonzero(np.abs(o) > 1e-12) == 1 for o in offsets)  # one entry each
    assert np.allclose([np.abs(o).max() for o in offsets], 0.2)
    g = est.estimate(theta, specs, runner.run_many(specs))
    assert np.allclose(g.gradient, runner.grad_z(theta), rtol=1e-9, atol=1e-8)
    assert g.details["pairs_per_entry"] == allocate_pairs(20, DEFAULT_ALLOCATION).tolist()
    assert g.standard_error is None  # entries with one pair have no spread


def test_finite_difference__one_sided_at_a_bound_and_rejects_wrong_batches(runner) -> None:
    est = FiniteDifferenceEstimator(pairs=2 * N, allocation=(1.0,) * N)
    linear = AnalyticRunner(np.zeros(N), runner.b)
    theta = THETA_0.copy()
    theta[-1] = THETA_LOWER[-1]  # theta_g on its lower bound: its minus side is clipped
    specs = est.plan(theta, 1, 0)
    assert specs[-1].theta[-1] == THETA_LOWER[-1]
    g = est.estimate(theta, specs, linear.run_many(specs))
    # the clipped entry divides by the distance actually taken (one-sided, exact on a linear
    # J); two pairs per entry give a standard error (0: the runner has no noise)
    assert np.allclose(g.gradient, runner.b, rtol=1e-9, atol=1e-8)
    assert g.standard_error is not None and np.allclose(g.standard_error, 0.0, atol=1e-6)
    with pytest.raises(ValueError, match="expected pairs of outcomes, got 55"):
        est.estimate(theta, specs, runner.run_many(specs[:-1]))
    # recorded pairs in another order and number (the offline update): the same slopes
    pairs = [specs[i : i + 2] for i in range(0, len(specs), 2)][1::2][::-1]  # one per entry
    again = est.estimate(theta, sum(pairs, []), linear.run_many(sum(pairs, [])))
    assert np.allclose(again.gradient, runner.b, rtol=1e-9, atol=1e-8)
    mixed = [specs[0], specs[5]]  # two sides of different entries: no coordinate pair
    with pytest.raises(ValueError, match="differs in 2 entries"):
        est.estimate(theta, mixed, linear.run_many(mixed))
    with pytest.raises(ValueError, match="step"):
        FiniteDifferenceEstimator(step=0.0)
    with pytest.raises(ValueError, match="must be >= 14"):
        FiniteDifferenceEstimator(pairs=3)


def test_lstd_dpg__plans_exploring_episodes_with_transitions() -> None:
    est = LstdDpgEstimator(episodes=3)
    specs = est.plan(THETA_0, 2, 7)
    assert len(specs) == 3 and all(s.transitions and s.exploration.enabled for s in specs)
    assert len({s.seed for s in specs}) == 3 and len({s.exploration_seed for s in specs}) == 3
    assert specs == est.plan(THETA_0, 2, 7)  # a function of (update, base seed) only


def test_finite_difference__merge_pools_the_seeds(runner) -> None:
    theta = from_normalized(np.full(N, 0.1))
    a = finite_difference_gradient(runner, theta, seeds=[0, 1], step=0.2)
    b = finite_difference_gradient(runner, theta, seeds=[2], step=0.2)
    both = merge([a, b])
    assert both.seeds == (0, 1, 2) and both.per_seed.shape == (3, N)
    np.testing.assert_allclose(both.gradient, runner.grad_z(theta), rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="share seeds"):
        merge([a, a])
    with pytest.raises(ValueError, match="differ"):
        merge([a, finite_difference_gradient(runner, theta, seeds=[5], step=0.3)])
