"""The learnable MPC parameters theta (paper eq. ``approx``): layout, theta_0 and bounds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# (name, size, theta_0 entry, lower bound, upper bound) in the order of the paper:
# theta = {theta_l, theta_eta, theta_nu, theta_a, theta_kappa, theta_d, theta_g}
THETA_BLOCKS: tuple[tuple[str, int, float, float, float], ...] = (
    ("theta_l", 2, 0.55, 0.0, 1e3),  # path-following weight, Theta_l = diag(theta_l)^2
    ("theta_eta", 3, 3.0, 0.0, 1e3),  # terminal pose weight, Theta_eta = diag(theta_eta)^2
    ("theta_nu", 3, 3.0, 0.0, 1e3),  # terminal velocity weight, Theta_nu = diag(theta_nu)^2
    ("theta_a", 3, 1e-7, -1e3, 1e3),  # additive model force (N, N, Nm)
    ("theta_kappa", 1, 60.0, 0.0, 1e5),  # docking-region penalty weight
    ("theta_d", 1, 35.0, 1e-6, 1e5),  # terminal-cost weight (> 0)
    ("theta_g", 1, 0.5, 0.0, 0.99),  # obstacle-constraint tightening (g_n <= 1 always)
)


@dataclass(frozen=True)
class ThetaLayout:
    names: tuple[str, ...]
    sizes: tuple[int, ...]

    @property
    def size(self) -> int:
        return sum(self.sizes)

    def slices(self) -> dict[str, slice]:
        out, k = {}, 0
        for name, n in zip(self.names, self.sizes, strict=False):
            out[name] = slice(k, k + n)
            k += n
        return out

    def split(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        theta = np.asarray(theta, dtype=float)
        return {name: theta[sl] for name, sl in self.slices().items()}

    def labels(self) -> list[str]:
        """One label per entry, e.g. theta_eta[2]."""
        return [
            f"{name}[{i}]" if n > 1 else name
            for name, n in zip(self.names, self.sizes, strict=False)
            for i in range(n)
        ]


THETA = ThetaLayout(tuple(b[0] for b in THETA_BLOCKS), tuple(b[1] for b in THETA_BLOCKS))


def _expand(column: int) -> np.ndarray:
    return np.concatenate([np.full(b[1], b[column], dtype=float) for b in THETA_BLOCKS])


THETA_0 = _expand(2)
THETA_LOWER = _expand(3)
THETA_UPPER = _expand(4)


def validate_theta(theta: object) -> np.ndarray:
    """theta as a float array, or ValueError with the reason (length, finiteness, bounds)."""
    try:
        arr = np.asarray(theta, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"theta must be numeric: {exc}") from exc
    if arr.size != THETA.size:
        raise ValueError(f"theta must have {THETA.size} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        bad = [THETA.labels()[i] for i in np.flatnonzero(~np.isfinite(arr))]
        raise ValueError(f"theta must be finite; not finite: {bad}")
    out = (arr < THETA_LOWER) | (arr > THETA_UPPER)
    if np.any(out):
        i = int(np.flatnonzero(out)[0])
        raise ValueError(
            f"{THETA.labels()[i]} = {arr[i]} outside [{THETA_LOWER[i]}, {THETA_UPPER[i]}]"
        )
    return arr
