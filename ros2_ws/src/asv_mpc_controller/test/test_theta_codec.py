"""theta's one codec (issue 27): the flat vector <-> the controller's seven ROS array
parameters, used by the controller node, the learner's worker client, the presets and the
study; a missing or wrongly sized part is named."""

from __future__ import annotations

import numpy as np
import pytest

from asv_mpc_controller.theta import THETA, THETA_0, THETA_LOWER, THETA_UPPER


def test_round_trip__is_exact_for_a_random_theta() -> None:
    rng = np.random.default_rng(3)
    theta = rng.uniform(np.maximum(THETA_LOWER, -50.0), np.minimum(THETA_UPPER, 50.0))
    params = THETA.to_parameters(theta)
    assert list(params) == list(THETA.names)
    assert [len(v) for v in params.values()] == list(THETA.sizes)
    assert all(type(x) is float for v in params.values() for x in v)
    back = THETA.from_parameters(params)
    assert np.array_equal(back, theta)


def test_parts__are_the_paper_blocks_in_order() -> None:
    params = THETA.to_parameters(np.arange(THETA.size, dtype=float))
    assert params["theta_l"] == [0.0, 1.0]
    assert params["theta_eta"] == [2.0, 3.0, 4.0]
    assert params["theta_g"] == [float(THETA.size - 1)]


def test_from_parameters__order_of_the_mapping_does_not_matter() -> None:
    params = THETA.to_parameters(THETA_0)
    reordered = dict(reversed(list(params.items())))
    assert np.array_equal(THETA.from_parameters(reordered), THETA_0)


def test_missing_part__is_named() -> None:
    params = THETA.to_parameters(THETA_0)
    del params["theta_kappa"]
    with pytest.raises(ValueError, match="theta_kappa is missing"):
        THETA.from_parameters(params)


def test_wrong_size__is_named_with_both_sizes() -> None:
    params = THETA.to_parameters(THETA_0)
    params["theta_a"] = [1.0, 2.0]
    with pytest.raises(ValueError, match="theta_a needs 3 values, got 2"):
        THETA.from_parameters(params)


def test_non_numeric_part__is_refused() -> None:
    params = THETA.to_parameters(THETA_0)
    params["theta_d"] = ["x"]
    with pytest.raises(ValueError, match="theta_d must be numeric"):
        THETA.from_parameters(params)


def test_to_parameters__refuses_a_wrong_length() -> None:
    with pytest.raises(ValueError, match=f"{THETA.size} entries, got 3"):
        THETA.to_parameters(np.zeros(3))
