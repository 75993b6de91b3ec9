"""The learnable MPC parameters theta (paper eq. ``approx``): layout, theta_0 and bounds."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from asv_model.vessel import VesselConfig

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
# magnitude, and a fraction of the vessel's thrust for theta_a (whose theta_0, 1e-7, is no
# magnitude at all): THETA_A_SCALE_FRACTION below; the last column is the default vessel's.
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

    def to_parameters(self, theta: np.ndarray) -> dict[str, list[float]]:
        """theta as the controller's ROS array parameters, one per part (name -> floats)."""
        theta = np.asarray(theta, dtype=float).ravel()
        if theta.size != self.size:
            raise ValueError(f"theta must have {self.size} entries, got {theta.size}")
        return {name: [float(v) for v in theta[sl]] for name, sl in self.slices().items()}

    def from_parameters(self, values: Mapping[str, Sequence[float]]) -> np.ndarray:
        """The flat theta from its parts (the inverse of :meth:`to_parameters`); ValueError
        naming a missing part or one of the wrong size. Bounds are :func:`validate_theta`'s."""
        parts = []
        for name, sl in self.slices().items():
            if name not in values:
                raise ValueError(f"theta part {name} is missing")
            try:
                part = np.asarray(list(values[name]), dtype=float).ravel()
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{name} must be numeric: {exc}") from exc
            if part.size != sl.stop - sl.start:
                raise ValueError(f"{name} needs {sl.stop - sl.start} values, got {part.size}")
            parts.append(part)
        return np.concatenate(parts)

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
#: theta_a's unit in normalised coordinates as a fraction of the vessel's largest f_max, its
#: yaw entry times the largest thruster lever arm |lx|: 0.025 x 200 N = 5 N and 5 N x 3.5 m
#: = 17.5 N m on the default vessel, 0.05 N and 0.025 N m on CyberShip II (2 N azimuths).
THETA_A_SCALE_FRACTION = 0.025


def theta_scale(largest_force: float = 200.0, lever_arm: float = 3.5) -> np.ndarray:
    """The scale of theta's normalised coordinates for a vessel whose largest thruster f_max
    is ``largest_force`` (N) and largest |lx| is ``lever_arm`` (m); the defaults are the default
    vessel's. Weights: their theta_0 magnitude; theta_a: a fraction of the thrust."""
    if not (np.isfinite(largest_force) and largest_force > 0.0):
        raise ValueError(f"largest_force must be finite and > 0, got {largest_force}")
    if not (np.isfinite(lever_arm) and lever_arm > 0.0):
        raise ValueError(f"lever_arm must be finite and > 0, got {lever_arm}")
    scale = _expand(5)
    sl = THETA.slices()["theta_a"]
    force = THETA_A_SCALE_FRACTION * largest_force
    scale[sl] = (force, force, force * lever_arm)
    return scale


THETA_SCALE = theta_scale()  # the default vessel's


@dataclass(frozen=True, eq=False)
class ThetaCoordinates:
    """theta's normalised coordinates z = (theta - origin) / scale, in which the learner
    perturbs, steps and takes finite differences. The scale depends on the vessel (theta_a is
    a force): :func:`coordinates_for_vessel`; the controller offers its own as the read-only
    parameter ``theta_scale``."""

    scale: np.ndarray = field(default_factory=lambda: THETA_SCALE.copy())
    origin: np.ndarray = field(default_factory=lambda: THETA_0.copy())

    def __post_init__(self) -> None:
        for name in ("scale", "origin"):
            value = np.asarray(getattr(self, name), dtype=float).ravel()
            if value.size != THETA.size or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be {THETA.size} finite values, got {value}")
            object.__setattr__(self, name, value)
        if not np.all(self.scale > 0.0):
            raise ValueError(f"scale must be > 0 everywhere, got {self.scale}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ThetaCoordinates):
            return NotImplemented
        return bool(
            np.array_equal(self.scale, other.scale) and np.array_equal(self.origin, other.origin)
        )

    def __hash__(self) -> int:
        return hash((tuple(self.scale.tolist()), tuple(self.origin.tolist())))

    def to_normalized(self, theta: np.ndarray) -> np.ndarray:
        return (np.asarray(theta, dtype=float) - self.origin) / self.scale

    def from_normalized(self, z: np.ndarray) -> np.ndarray:
        return self.origin + self.scale * np.asarray(z, dtype=float)

    def moved(self, theta: np.ndarray, dz: np.ndarray) -> np.ndarray:
        """theta + scale * dz, projected onto theta's box."""
        moved = np.asarray(theta, dtype=float) + self.scale * np.asarray(dz, dtype=float)
        return np.clip(moved, THETA_LOWER, THETA_UPPER)

    def distance(self, theta_a: np.ndarray, theta_b: np.ndarray) -> np.ndarray:
        """(theta_a - theta_b) / scale: a difference of thetas in normalised units."""
        return (np.asarray(theta_a, dtype=float) - np.asarray(theta_b, dtype=float)) / self.scale


DEFAULT_COORDINATES = ThetaCoordinates()


def coordinates_for_vessel(vessel: VesselConfig) -> ThetaCoordinates:
    """theta's normalised coordinates for ``vessel`` (its largest f_max and lever arm), about
    theta_0."""
    scale = theta_scale(
        max(t.f_max for t in vessel.thrusters), max(abs(t.lx) for t in vessel.thrusters)
    )
    return ThetaCoordinates(scale)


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
    """z = (theta - theta_0) / scale in the default vessel's coordinates."""
    return DEFAULT_COORDINATES.to_normalized(theta)


def from_normalized(z: np.ndarray) -> np.ndarray:
    """theta = theta_0 + scale * z (inverse of :func:`to_normalized`)."""
    return DEFAULT_COORDINATES.from_normalized(z)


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
