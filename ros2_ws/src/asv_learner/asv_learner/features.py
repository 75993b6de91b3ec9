"""State features of the value-function baseline V_v(s) = Phi(s)^T v (paper eq. ``V_v``).

Phi is every monomial of degree <= 2 of the normalised state z = (s - offset) / scale:
[1, z_1..z_n, z_i z_j for i <= j] -- 1 + n + n(n+1)/2 terms (28 for the 6 vessel states).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def quadratic_feature_count(n_states: int) -> int:
    """Number of monomials of degree <= 2 in ``n_states`` variables."""
    if n_states < 0:
        raise ValueError(f"n_states: must be >= 0, got {n_states}")
    return 1 + n_states + n_states * (n_states + 1) // 2


def _pairs(n_states: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    return np.triu_indices(n_states)  # (i, j) with i <= j, row-major: (0,0), (0,1), ...


def quadratic_features(z: ArrayLike) -> FloatArray:
    """Phi(z) = [1, z, z_i z_j (i <= j)] for one state (n,) -> (n_phi,) or a batch (K, n)."""
    arr = np.asarray(z, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise ValueError(f"z: expected shape (n,) or (K, n), got {arr.shape}")
    batch = np.atleast_2d(arr)
    i, j = _pairs(batch.shape[1])
    phi = np.concatenate(
        [np.ones((batch.shape[0], 1)), batch, batch[:, i] * batch[:, j]],
        axis=1,
    )
    return phi[0] if arr.ndim == 1 else phi


def quadratic_feature_names(names: Sequence[str]) -> list[str]:
    """Human-readable names of the entries of :func:`quadratic_features` (same order)."""
    i, j = _pairs(len(names))
    return ["1", *names, *(f"{names[a]}*{names[b]}" for a, b in zip(i, j, strict=True))]


class StateNormalizer:
    """Fixed affine normalisation z = (s - offset) / scale of the state.

    Components listed in ``angle_indices`` are wrapped: s_i - offset_i is mapped to (-pi, pi]
    before scaling, so a heading feature is continuous across the +-pi seam of psi.
    """

    def __init__(
        self,
        offset: ArrayLike,
        scale: ArrayLike,
        angle_indices: Sequence[int] = (),
    ) -> None:
        off = np.array(offset, dtype=np.float64).reshape(-1)
        sc = np.array(scale, dtype=np.float64).reshape(-1)
        if off.shape != sc.shape:
            raise ValueError(f"offset {off.shape} and scale {sc.shape} must have the same length")
        if not np.all(np.isfinite(off)):
            raise ValueError("offset: must be finite")
        if not (np.all(np.isfinite(sc)) and np.all(sc > 0)):
            raise ValueError("scale: every entry must be finite and > 0")
        idx = tuple(int(k) for k in angle_indices)
        if any(not 0 <= k < off.size for k in idx):
            raise ValueError(f"angle_indices: {idx} out of range for {off.size} states")
        off.setflags(write=False)
        sc.setflags(write=False)
        self.offset = off
        self.scale = sc
        self.angle_indices = idx

    @property
    def n_states(self) -> int:
        return int(self.offset.size)

    def __call__(self, states: ArrayLike) -> FloatArray:
        """Normalise one state (n,) or a batch (K, n)."""
        arr = np.asarray(states, dtype=np.float64)
        if arr.shape[-1:] != (self.n_states,) or arr.ndim not in (1, 2):
            raise ValueError(f"states: expected shape (n,) or (K, n) with n = {self.n_states}")
        d = arr - self.offset
        if self.angle_indices:
            d = d.copy()
            k = list(self.angle_indices)
            d[..., k] = np.pi - np.mod(np.pi - d[..., k], 2.0 * np.pi)  # into (-pi, pi]
        return d / self.scale


class StateFeatures:
    """Phi(s) = quadratic_features(normaliser(s)): the feature map of V_v (eq. ``V_v``)."""

    def __init__(self, normalizer: StateNormalizer) -> None:
        self.normalizer = normalizer

    @property
    def n_features(self) -> int:
        return quadratic_feature_count(self.normalizer.n_states)

    def __call__(self, states: ArrayLike) -> FloatArray:
        return quadratic_features(self.normalizer(states))
