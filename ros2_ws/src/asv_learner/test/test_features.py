"""Quadratic state features and the fixed state normaliser."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from asv_learner.features import (
    StateFeatures,
    StateNormalizer,
    quadratic_feature_count,
    quadratic_feature_names,
    quadratic_features,
)


def test_quadratic_features__six_states__28_terms() -> None:
    assert quadratic_feature_count(6) == 28
    assert quadratic_features(np.ones(6)).shape == (28,)
    assert quadratic_features(np.ones((7, 6))).shape == (7, 28)
    assert len(quadratic_feature_names(list("abcdef"))) == 28


def test_quadratic_features__are_exactly_the_monomials_of_degree_at_most_two() -> None:
    # Independent construction: every exponent vector with total degree <= 2, evaluated as a
    # product of powers; the features must be that set (each once, nothing else).
    rng = np.random.default_rng(3)
    z = rng.normal(size=(50, 6))
    exponents = [e for e in itertools.product(range(3), repeat=6) if sum(e) <= 2]
    assert len(exponents) == 28
    expected = np.stack([np.prod(z ** np.array(e), axis=1) for e in exponents], axis=1)
    phi = quadratic_features(z)
    # match columns one to one (values on 50 random points identify a monomial)
    matched = set()
    for j in range(phi.shape[1]):
        hits = [i for i in range(28) if np.allclose(phi[:, j], expected[:, i], rtol=1e-12)]
        assert len(hits) == 1
        matched.add(hits[0])
    assert matched == set(range(28))


def test_quadratic_features__order_and_names() -> None:
    phi = quadratic_features(np.array([2.0, 3.0]))
    np.testing.assert_array_equal(phi, [1.0, 2.0, 3.0, 4.0, 6.0, 9.0])
    assert quadratic_feature_names(["x", "y"]) == ["1", "x", "y", "x*x", "x*y", "y*y"]


def test_quadratic_features__batch_equals_rows() -> None:
    z = np.random.default_rng(0).normal(size=(5, 6))
    batch = quadratic_features(z)
    for i in range(5):
        np.testing.assert_array_equal(batch[i], quadratic_features(z[i]))
    with pytest.raises(ValueError):
        quadratic_features(np.zeros((2, 2, 2)))


def test_state_normalizer__affine_and_wraps_heading() -> None:
    norm = StateNormalizer(offset=[1.0, 2.0, 2.0], scale=[2.0, 4.0, np.pi], angle_indices=[2])
    z = norm(np.array([[3.0, 0.0, 2.0 + 0.5], [1.0, 2.0, 2.0 - 2 * np.pi + 0.5]]))
    np.testing.assert_allclose(z[:, 0], [1.0, 0.0])
    np.testing.assert_allclose(z[:, 1], [-0.5, 0.0])
    np.testing.assert_allclose(z[:, 2], [0.5 / np.pi, 0.5 / np.pi])  # same heading, 2 pi apart
    # the wrapped difference lies in (-pi, pi]
    psi = np.linspace(-20.0, 20.0, 401)
    states = np.stack([np.zeros_like(psi), np.zeros_like(psi), psi], axis=1)
    d = norm(states)[:, 2] * np.pi
    assert np.all(d > -np.pi) and np.all(d <= np.pi + 1e-12)
    np.testing.assert_allclose(np.cos(d), np.cos(psi - 2.0), atol=1e-12)
    # the seam itself: +-pi both map to +pi
    seam = StateNormalizer(offset=[0.0], scale=[1.0], angle_indices=[0])
    np.testing.assert_array_equal(seam(np.array([[np.pi], [-np.pi]]))[:, 0], [np.pi, np.pi])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"offset": [0.0, 0.0], "scale": [1.0]},
        {"offset": [0.0], "scale": [0.0]},
        {"offset": [0.0], "scale": [-1.0]},
        {"offset": [np.nan], "scale": [1.0]},
        {"offset": [0.0], "scale": [1.0], "angle_indices": [1]},
    ],
)
def test_state_normalizer__invalid__raises(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        StateNormalizer(**kwargs)


def test_state_features__compose_normaliser_and_monomials() -> None:
    norm = StateNormalizer(offset=[1.0, -1.0], scale=[2.0, 0.5])
    phi = StateFeatures(norm)
    s = np.array([3.0, 0.0])  # z = [1, 2]
    np.testing.assert_allclose(phi(s), [1.0, 1.0, 2.0, 1.0, 2.0, 4.0])
    assert phi.n_features == 6
