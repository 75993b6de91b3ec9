"""Vessel description (paper eq. ``con-dyn``): mass/damping matrices and thruster layout.

Loaded from a vessel YAML (``config/vessel_*.yaml``); either the non-dimensional "bis" form
(M'', D'' with mass, length, g; Fossen's Froude scaling) or dimensional M and D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from asv_common.config_io import ConfigError, config_path, load_yaml, require

PACKAGE_DIR = Path(__file__).resolve().parent
Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class ThrusterConfig:
    """One thruster; its column of T(alpha) is [cos a, sin a, lx sin a - ly cos a]."""

    name: str
    kind: Literal["tunnel", "azimuth"]
    lx: float
    ly: float
    f_min: float
    f_max: float
    # tunnel: fixed angle; azimuth: centre of the allowed range, |alpha - centre| <= alpha_max
    alpha: float = math.pi / 2
    alpha_max: float = 0.0

    def __post_init__(self) -> None:
        require(self.f_min <= self.f_max, f"thruster {self.name}.f_min", "must be <= f_max")
        if self.kind == "azimuth":
            require(
                0.0 < self.alpha_max < math.pi,
                f"thruster {self.name}.alpha_max",
                "an azimuth needs 0 < alpha_max < pi (a forbidden sector must remain)",
            )
            require(self.f_min >= 0.0, f"thruster {self.name}.f_min", "azimuth thrust is >= 0")

    @property
    def alpha_bounds(self) -> tuple[float, float]:
        if self.kind == "tunnel":
            return (self.alpha, self.alpha)
        return (self.alpha - self.alpha_max, self.alpha + self.alpha_max)

    @property
    def forbidden_direction(self) -> float:
        """Angle at the centre of an azimuth's forbidden sector."""
        return self.alpha + math.pi


@dataclass(frozen=True)
class VesselConfig:
    """3-DOF vessel: M nu_dot + D nu = T(alpha) f + tau_a (eq. con-dyn)."""

    name: str
    radius: float  # r0: radius of the circle that contains the hull (m)
    thrusters: tuple[ThrusterConfig, ...]
    mass: float = 0.0
    length: float = 0.0
    gravity: float = 9.8
    mass_matrix_nondim: Matrix3 | None = None
    damping_matrix_nondim: Matrix3 | None = None
    mass_matrix: Matrix3 | None = None
    damping_matrix: Matrix3 | None = None

    def __post_init__(self) -> None:
        require(self.radius > 0.0, "radius", "must be > 0")
        require(len(self.thrusters) >= 1, "thrusters", "at least one thruster")
        nondim = self.mass_matrix_nondim is not None or self.damping_matrix_nondim is not None
        dim = self.mass_matrix is not None or self.damping_matrix is not None
        require(nondim != dim, "mass_matrix", "give either the *_nondim pair or M and D, not both")
        if nondim:
            require(
                self.mass_matrix_nondim is not None and self.damping_matrix_nondim is not None,
                "damping_matrix_nondim",
                "both mass_matrix_nondim and damping_matrix_nondim are needed",
            )
            require(self.mass > 0.0, "mass", "must be > 0 with non-dimensional matrices")
            require(self.length > 0.0, "length", "must be > 0 with non-dimensional matrices")
        else:
            require(
                self.mass_matrix is not None and self.damping_matrix is not None,
                "damping_matrix",
                "both mass_matrix and damping_matrix are needed",
            )
        m = self.M
        require(np.allclose(m, m.T), "mass_matrix", "must be symmetric")
        require(bool(np.all(np.linalg.eigvalsh(m) > 0)), "mass_matrix", "must be positive definite")
        names = [t.name for t in self.thrusters]
        require(len(set(names)) == len(names), "thrusters", "names must be unique")

    @property
    def M(self) -> np.ndarray:
        if self.mass_matrix is not None:
            return np.array(self.mass_matrix, dtype=float)
        scale = np.diag([1.0, 1.0, self.length])
        return self.mass * scale @ np.array(self.mass_matrix_nondim, dtype=float) @ scale

    @property
    def D(self) -> np.ndarray:
        if self.damping_matrix is not None:
            return np.array(self.damping_matrix, dtype=float)
        scale = np.diag([1.0, 1.0, self.length])
        factor = self.mass * math.sqrt(self.gravity / self.length)
        return factor * scale @ np.array(self.damping_matrix_nondim, dtype=float) @ scale

    @property
    def n_thrusters(self) -> int:
        return len(self.thrusters)

    @property
    def f_min(self) -> np.ndarray:
        return np.array([t.f_min for t in self.thrusters])

    @property
    def f_max(self) -> np.ndarray:
        return np.array([t.f_max for t in self.thrusters])

    @property
    def alpha_min(self) -> np.ndarray:
        return np.array([t.alpha_bounds[0] for t in self.thrusters])

    @property
    def alpha_max(self) -> np.ndarray:
        return np.array([t.alpha_bounds[1] for t in self.thrusters])

    @property
    def azimuth_indices(self) -> tuple[int, ...]:
        return tuple(i for i, t in enumerate(self.thrusters) if t.kind == "azimuth")

    @property
    def tunnel_indices(self) -> tuple[int, ...]:
        return tuple(i for i, t in enumerate(self.thrusters) if t.kind == "tunnel")


def load_vessel(path: str | Path | None = None) -> VesselConfig:
    """Load a vessel YAML; ``None`` loads the shipped default (scaled Northern Clipper)."""
    if path is None:
        path = config_path(PACKAGE_DIR, "vessel_default.yaml")
    return load_yaml(VesselConfig, path)


__all__ = ["ConfigError", "ThrusterConfig", "VesselConfig", "load_vessel"]
