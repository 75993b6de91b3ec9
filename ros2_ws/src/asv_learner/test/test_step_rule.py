"""experiment.StepRule, the one step of the learning loop: the trust-region step in z and the
paper's literal step in theta's units (eq. update theta), both projected onto theta's box."""

from __future__ import annotations

import numpy as np
import pytest

from asv_learner.experiment import StepRule
from asv_mpc_controller.theta import (
    DEFAULT_COORDINATES,
    THETA,
    THETA_0,
    THETA_LOWER,
    THETA_UPPER,
    ThetaCoordinates,
    theta_scale,
)

N = THETA.size
LABELS = THETA.labels()
D = LABELS.index("theta_d")


def random_theta(rng: np.random.Generator) -> np.ndarray:
    """A theta inside the box, some entries on a bound."""
    lo, hi = np.maximum(THETA_LOWER, -50.0), np.minimum(THETA_UPPER, 50.0)
    theta = rng.uniform(lo, hi)
    on = rng.random(N) < 0.2
    theta[on] = np.where(rng.random(on.sum()) < 0.5, THETA_LOWER[on], THETA_UPPER[on])
    return theta


def random_coordinates(rng: np.random.Generator) -> ThetaCoordinates:
    return ThetaCoordinates(theta_scale(float(10.0 ** rng.uniform(0, 3)), rng.uniform(0.2, 5)))


def test_box__the_controllers_theta_d_positive_theta_a_either_sign() -> None:
    assert THETA_LOWER[D] > 0.0
    for i, name in enumerate(LABELS):
        if name.startswith("theta_a"):
            assert THETA_LOWER[i] < 0.0 < THETA_UPPER[i]  # a model force: either sign
        else:
            assert THETA_LOWER[i] >= 0.0  # weights, theta_g


def test_moved__never_leaves_the_box_and_is_the_nearest_point() -> None:
    """The projection every step is taken through (ThetaCoordinates.moved)."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        coordinates = random_coordinates(rng)
        theta = random_theta(rng)
        dz = rng.normal(scale=10.0 ** rng.uniform(-2, 4), size=N)
        raw = theta + coordinates.scale * dz
        proj = coordinates.moved(theta, dz)
        assert np.all(proj >= THETA_LOWER) and np.all(proj <= THETA_UPPER)
        inside = (raw >= THETA_LOWER) & (raw <= THETA_UPPER)
        np.testing.assert_array_equal(proj[inside], raw[inside])
        # nearest point: no random feasible point is closer
        feasible = np.clip(proj + rng.normal(size=(20, N)), THETA_LOWER, THETA_UPPER)
        assert np.all(np.linalg.norm(feasible - raw, axis=1) >= np.linalg.norm(proj - raw) - 1e-9)


@pytest.mark.parametrize("rule", ["trust_region", "paper"])
def test_step_rule__random_steps__box_trust_region_and_descent_hold(rule: str) -> None:
    rng = np.random.default_rng(1)
    for _ in range(500):
        coordinates = random_coordinates(rng)
        theta = random_theta(rng)
        gradient_z = rng.normal(scale=10.0 ** rng.uniform(-3, 3), size=N)
        step = StepRule(
            learning_rate=float(10.0 ** rng.uniform(-3, 0)),
            trust_region=float(rng.exponential()) + 1e-6,
            rule=rule,  # type: ignore[arg-type]
        )
        dz, clipped = step.step(gradient_z, coordinates)
        after = coordinates.moved(theta, dz)
        assert np.all(after >= THETA_LOWER) and np.all(after <= THETA_UPPER)
        unshortened = np.linalg.norm(step.learning_rate * gradient_z)
        if rule == "trust_region":
            assert np.linalg.norm(dz) <= step.trust_region * (1 + 1e-12)
            assert clipped == (unshortened > step.trust_region)
        else:
            assert not clipped  # no radius
        # a descent direction of J in theta (or no move), after the projection too
        assert float((after - theta) @ (gradient_z / coordinates.scale)) <= 1e-12


def test_step_rule__paper__is_minus_alpha_grad_theta_in_thetas_own_units() -> None:
    grad_theta = np.linspace(-2.0, 3.0, N)  # dJ/dtheta
    alpha = 1e-3
    paper = StepRule(learning_rate=alpha, rule="paper")
    afters = []
    for coordinates in (DEFAULT_COORDINATES, ThetaCoordinates(theta_scale(2.0, 0.5))):
        gradient_z = grad_theta * coordinates.scale  # dJ/dz = scale * dJ/dtheta
        dz, clipped = paper.step(gradient_z, coordinates)
        after = coordinates.moved(THETA_0, dz)
        np.testing.assert_allclose(after, THETA_0 - alpha * grad_theta, rtol=1e-12, atol=1e-15)
        assert not clipped
        afters.append(after)
    # theta's units: the step does not depend on the coordinates' scale ...
    np.testing.assert_allclose(afters[0], afters[1], rtol=1e-12, atol=1e-15)
    # ... and no trust region: a step far longer than the trust region's is taken whole
    big = StepRule(learning_rate=1.0, trust_region=0.2, rule="paper")
    dz, clipped = big.step(np.full(N, 50.0), DEFAULT_COORDINATES)
    assert not clipped
    np.testing.assert_allclose(dz, -50.0 / DEFAULT_COORDINATES.scale**2, rtol=1e-14)
    assert np.linalg.norm(dz) > 0.2


def test_step_rule__natural__steps_along_w_in_either_rule() -> None:
    """w_z (the natural gradient in z) is scale * w_z in theta's units: the paper rule steps
    theta by -alpha scale w_z, the trust-region rule by the same in z (dz = -alpha w_z)."""
    coordinates = ThetaCoordinates(theta_scale(2.0, 0.5))
    w_z = np.linspace(-0.5, 0.5, N)
    dz, clipped = StepRule(learning_rate=0.1, rule="paper").step(w_z, coordinates, natural=True)
    np.testing.assert_allclose(dz, -0.1 * w_z, rtol=1e-12, atol=1e-18)
    assert not clipped
    dz_tr, _ = StepRule(learning_rate=0.1, trust_region=10.0).step(w_z, coordinates, natural=True)
    np.testing.assert_array_equal(dz_tr, -0.1 * w_z)


def test_step_rule__trust_region_scales_keeping_direction() -> None:
    rule = StepRule(learning_rate=1.0, trust_region=1.0)
    g = np.zeros(N)
    g[:2] = [3.0, 4.0]
    dz, clipped = rule.step(g, DEFAULT_COORDINATES)
    np.testing.assert_allclose(dz[:2], [-0.6, -0.8])
    assert clipped and np.all(dz[2:] == 0.0)
    dz, clipped = rule.step(g / 10, DEFAULT_COORDINATES)
    np.testing.assert_allclose(dz[:2], [-0.3, -0.4])
    assert not clipped


def test_step_rule__projection_keeps_theta_d_positive() -> None:
    gradient_z = np.zeros(N)
    gradient_z[D] = 1e6  # a huge push towards theta_d -> -inf
    dz, _ = StepRule(learning_rate=1.0, rule="paper").step(gradient_z, DEFAULT_COORDINATES)
    after = DEFAULT_COORDINATES.moved(THETA_0, dz)
    assert after[D] == THETA_LOWER[D] > 0.0
    np.testing.assert_array_equal(np.delete(after, D), np.delete(THETA_0, D))


def test_step_rule__refuses_bad_input() -> None:
    for rule in ("trust_region", "paper"):
        step = StepRule(rule=rule)  # type: ignore[arg-type]
        bad = np.zeros(N)
        bad[3] = np.nan
        with pytest.raises(ValueError, match="gradient: contains NaN"):
            step.step(bad, DEFAULT_COORDINATES)
        with pytest.raises(ValueError, match="gradient: 13 entries"):
            step.step(np.zeros(N - 1), DEFAULT_COORDINATES)
    for bad_field in (
        {"learning_rate": 0.0},
        {"trust_region": 0.0},
        {"momentum": -0.1},
        {"backtracks": -1},
        {"rule": "newton"},
    ):
        with pytest.raises(ValueError, match=f"^{next(iter(bad_field))}"):
            StepRule(**bad_field)  # type: ignore[arg-type]
