"""The learnable MPC parameters theta (paper eq. ``approx``): layout, theta_0 and bounds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# (name, size, theta_0 entry, lower bound, upper bound, scale) in the order of the paper:
# theta = {theta_l, theta_eta, theta_nu, theta_a, theta_kappa, theta_d, theta_g}.
#
# Bounds, each from the physics of its term (docs/learning.md, "theta bounds"):
# - theta_l, theta_eta, theta_nu, theta_kappa >= 0: weights (Theta = diag(theta)^2 is the same
#   for -theta; >= 0 removes the mirror image); upper 1e3 (1e5 for theta_kappa, a penalty on
#   squared metres) only keeps a step from making the cost's scale meaningless.
# - theta_a: an additive model force (N, N, N m); |theta_a| <= 1e3 is 2.5x the default
#   vessel's total thrust (400 N surge): a larger "model correction" could not be countered.
# - theta_d > 0: the terminal weight divides nothing but must not vanish (no terminal cost).
# - theta_g >= 0: a negative tightening would let the plan enter r_n + r0 (collision). No cap
#   at 1: the slacks keep the MPC feasible for any theta_g; the plan keeps
#   sqrt(1 + theta_g) (r_n + r0), and 3 (= 2 (r_n + r0)) lies far past the RL safe distance
#   sqrt(2) (r_n + r0) beyond which the obstacle term O costs nothing.
#
# Scale: the unit of theta's normalised coordinates z = (theta - theta_0) / scale, in which
# the learner steps and finite differences are taken: theta_0 itself where it is a natural
# magnitude, and a force of a few newtons (a torque of 3.5 m times that) for theta_a, whose
# theta_0 (1e-7) is no magnitude at all.
THETA_BLOCKS: tuple[tuple[str, int, float, float, float, float], ...] = (
    ("theta_l", 2, 0.55, 0.0, 1e3, 0.55),  # path-following weight, Theta_l = diag(theta_l)^2
    ("theta_eta", 3, 3.0, 0.0, 1e3, 3.0),  # terminal pose weight, Theta_eta = diag(theta_eta)^2
    ("theta_nu", 3, 3.0, 0.0, 1e3, 3.0),  # terminal velocity weight, Theta_nu = diag(theta_nu)^2
    ("theta_a", 3, 1e-7, -1e3, 1e3, 5.0),  # additive model force (N, N, N m)
    ("theta_kappa", 1, 60.0, 0.0, 1e5, 60.0),  # docking-region penalty weight
    ("theta_d", 1, 35.0, 1e-6, 1e5, 35.0),  # terminal-cost weight (> 0)
    ("theta_g", 1, 0.5, 0.0, 3.0, 0.5),  # obstacle-constraint tightening (eq. mpc_4)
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
THETA_SCALE = _expand(5)
THETA_SCALE[THETA.slices()["theta_a"].stop - 1] = 3.5 * 5.0  # yaw: the lever arm x the force


def theta_0_for_length_scale(length_scale: float) -> np.ndarray:
    """theta_0 for a scenario whose lengths are ``length_scale`` times the default's (e.g.
    config/scenario_cybership2.yaml: 1.255 / 7.62): theta_l / length_scale, so that the stage
    cost theta_l^2 ||p - P^ref||^2 (m^2) keeps its weight against xi and the slacks. The rest
    is unchanged: theta_eta, theta_nu and theta_kappa weigh terms divided by the terminal
    weight's ||eta_k - eta_d||^2 + delta (largely scale-free), theta_d and theta_g are
    dimensionless, theta_a is ~0 N."""
    if not length_scale > 0.0:
        raise ValueError(f"length_scale must be > 0, got {length_scale}")
    theta = THETA_0.copy()
    theta[THETA.slices()["theta_l"]] /= length_scale
    return validate_theta(theta)


def to_normalized(theta: np.ndarray) -> np.ndarray:
    """z = (theta - theta_0) / scale: the coordinates the learner steps in."""
    return (np.asarray(theta, dtype=float) - THETA_0) / THETA_SCALE


def from_normalized(z: np.ndarray) -> np.ndarray:
    """theta = theta_0 + scale * z (inverse of :func:`to_normalized`)."""
    return THETA_0 + THETA_SCALE * np.asarray(z, dtype=float)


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
