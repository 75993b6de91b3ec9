"""Freight-mission scenario (docs/design.md §2): start, dock, Bezier path, obstacles, region S.

Pure numpy; the geometry the simulator, the MPC and the figures share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from asv_common.config_io import config_path, load_yaml, require
from asv_model.dynamics import wrap_angle

PACKAGE_DIR = Path(__file__).resolve().parent
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
START_POSE_STREAM = 3  # SeedSequence([seed, stream]) of the start pose's draw (see disturbance)


@dataclass(frozen=True)
class ObstacleConfig:
    center: Vec2
    radius: float

    def __post_init__(self) -> None:
        require(self.radius > 0.0, "obstacle.radius", "must be > 0")


@dataclass(frozen=True)
class StageCostConfig:
    """RL stage cost L of eq. ``rl cost`` (docs/design.md §3)."""

    obstacle_weights: tuple[float, ...] = (5.0, 8.0, 8.0)  # c_n
    safe_distance: float = 1.0  # d_s
    region_penalty: float = 10.0  # kappa in Gamma
    singularity_rho: float = 1.0  # rho in xi
    singularity_epsilon: float = 1e-3  # epsilon in xi
    singularity_weights: Vec3 = (1.0, 1.0, 1.0)  # diag W in xi
    # h uses f_p / f_p,max ("normalised", default) or newtons ("newton", paper literal)
    force_units: Literal["normalised", "newton"] = "normalised"
    # subtract d from h in docking mode so that L is continuous at the switch (default off: paper)
    continuous_switch: bool = False

    def __post_init__(self) -> None:
        require(all(c >= 0 for c in self.obstacle_weights), "obstacle_weights", "must be >= 0")
        require(self.safe_distance >= 0.0, "safe_distance", "must be >= 0")
        require(self.region_penalty >= 0.0, "region_penalty", "must be >= 0")
        require(self.singularity_epsilon > 0.0, "singularity_epsilon", "must be > 0")
        require(all(w > 0 for w in self.singularity_weights), "singularity_weights", "must be > 0")


@dataclass(frozen=True)
class DisturbanceConfig:
    """tau_a per step (asv_sim.disturbance): N(bias, variance I) (paper: variance 1e-3, no
    bias), plus the sea state's current and Gauss-Markov force (off by default)."""

    variance: float = 1e-3
    bias: Vec3 = (0.0, 0.0, 0.0)  # constant generalised force in the body frame (N, N, Nm)
    bias_frame: Literal["body", "ned"] = "body"  # "ned": a current-like force fixed in NED (x, y)
    # a force fixed in NED (N), direction drawn per episode seed uniformly in
    # current_direction +- current_sector (rad, NED: 0 north, pi/2 east); 0: no current
    current_force: float = 0.0
    current_direction: float = 0.0
    current_sector: float = 0.0
    # first-order Gauss-Markov force per NED axis x, y and yaw moment: stationary std (N, N,
    # Nm; 0: off) and correlation time tau (s)
    gauss_markov_std: Vec3 = (0.0, 0.0, 0.0)
    gauss_markov_time: float = 30.0

    def __post_init__(self) -> None:
        require(self.variance >= 0.0, "disturbance.variance", "must be >= 0")
        require(self.current_force >= 0.0, "disturbance.current_force", "must be >= 0 N")
        require(
            0.0 <= self.current_sector <= math.pi,
            "disturbance.current_sector",
            "must be in [0, pi] rad (half-width)",
        )
        require(
            all(math.isfinite(v) for v in (self.current_force, self.current_direction)),
            "disturbance.current_direction",
            "must be finite",
        )
        require(
            all(s >= 0.0 for s in self.gauss_markov_std),
            "disturbance.gauss_markov_std",
            "must be >= 0",
        )
        require(self.gauss_markov_time > 0.0, "disturbance.gauss_markov_time", "must be > 0 s")


@dataclass(frozen=True)
class ScenarioConfig:
    name: str = "default"
    dt: float = 0.5
    start_pose: Vec3 = (0.0, 0.0, math.pi / 4)
    # per episode seed the start pose is drawn uniformly in start_pose +- start_pose_spread
    # (m, m, rad; 0: the fixed start A, the paper's)
    start_pose_spread: Vec3 = (0.0, 0.0, 0.0)
    start_velocity: Vec3 = (0.4, 0.0, 0.0)
    dock_pose: Vec3 = (21.3, 23.3, 8.4)  # heading 8.4 rad == 2.1168 rad (wrapped in all errors)
    # Cubic Bezier: P0, P1 given; P2 = B - path_lead * (cos psi_d, sin psi_d); P3 = B
    path_start: Vec2 = (0.0, 0.0)
    path_first_control: Vec2 = (10.0, 10.0)
    path_lead: float = 10.0
    reference_speed: float = 0.4  # v_ref (m/s) along the path for the MPC's P^ref_i
    projection_window: float = 5.0  # forward search window of the path projection (m)
    obstacles: tuple[ObstacleConfig, ...] = (
        ObstacleConfig((4.928, 7.673), 1.4),
        ObstacleConfig((15.319, 7.669), 1.7),
        ObstacleConfig((17.150, 17.196), 1.9),
    )
    # S = {p | A p <= b}
    safe_region_a: tuple[Vec2, ...] = (
        (-0.51929, 0.85460),
        (0.51929, -0.85460),
        (0.85460, 0.51929),
        (-0.85460, -0.51929),
    )
    safe_region_b: tuple[float, ...] = (12.8513, 16.1487, 30.8024, -15.3024)
    switch_distance: float = 42.5  # d
    dock_tolerance: float = 0.5  # d_error
    dock_speed_tolerance: float = 0.05  # ||nu|| bound for termination (pose_and_speed)
    termination: Literal["pose_and_speed", "pose_only"] = "pose_and_speed"
    step_cap: int = 1000
    truncation_cost: float = 1e4
    stage_cost: StageCostConfig = field(default_factory=StageCostConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)

    def __post_init__(self) -> None:
        require(self.dt > 0.0, "dt", "must be > 0")
        require(all(v >= 0.0 for v in self.start_pose_spread), "start_pose_spread", "must be >= 0")
        require(self.reference_speed >= 0.0, "reference_speed", "must be >= 0")
        require(self.projection_window > 0.0, "projection_window", "must be > 0")
        require(len(self.safe_region_a) == len(self.safe_region_b), "safe_region_b", "one per row")
        require(self.switch_distance > self.dock_tolerance, "switch_distance", "must be > d_error")
        require(self.dock_tolerance > 0.0, "dock_tolerance", "must be > 0")
        require(self.dock_speed_tolerance > 0.0, "dock_speed_tolerance", "must be > 0")
        require(self.step_cap >= 1, "step_cap", "must be >= 1")
        require(
            len(self.stage_cost.obstacle_weights) == len(self.obstacles),
            "stage_cost.obstacle_weights",
            f"need one weight per obstacle ({len(self.obstacles)})",
        )


class BezierPath:
    """Cubic Bezier with an arc-length table; projection searched forward from the last point."""

    def __init__(self, control_points: np.ndarray, samples: int = 4001) -> None:
        self.control_points = np.asarray(control_points, dtype=float)
        t = np.linspace(0.0, 1.0, samples)
        self._t = t
        self._points = self.point_at(t)
        seg = np.linalg.norm(np.diff(self._points, axis=0), axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length(self) -> float:
        return float(self._s[-1])

    @property
    def points(self) -> np.ndarray:
        return self._points

    def point_at(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)[..., None]
        p0, p1, p2, p3 = self.control_points
        return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t**2 * p2 + t**3 * p3

    def point_at_arclength(self, s: np.ndarray | float) -> np.ndarray:
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        t = np.interp(s, self._s, self._t)
        return self.point_at(t)

    def project(self, position: np.ndarray, s_from: float = 0.0, window: float = 5.0) -> float:
        """Arc length of the closest path point within [s_from, s_from + window]."""
        lo = np.searchsorted(self._s, s_from, side="left")
        hi = np.searchsorted(self._s, s_from + window, side="right")
        lo = min(lo, len(self._s) - 1)
        hi = max(hi, lo + 1)
        d2 = np.sum((self._points[lo:hi] - np.asarray(position)[:2]) ** 2, axis=1)
        return float(self._s[lo + int(np.argmin(d2))])


class Scenario:
    """Runtime scenario: the config plus the derived geometry."""

    def __init__(self, config: ScenarioConfig, vessel_radius: float) -> None:
        self.config = config
        self.vessel_radius = vessel_radius
        dock = np.array(config.dock_pose)
        heading = np.array([math.cos(dock[2]), math.sin(dock[2])])
        control = np.array(
            [
                config.path_start,
                config.path_first_control,
                dock[:2] - config.path_lead * heading,
                dock[:2],
            ]
        )
        self.path = BezierPath(control)
        self.dock_pose = dock
        self.obstacle_centers = np.array([o.center for o in config.obstacles]).reshape(-1, 2)
        self.obstacle_radii = np.array([o.radius for o in config.obstacles])
        self.safe_region_a = np.array(config.safe_region_a, dtype=float).reshape(-1, 2)
        self.safe_region_b = np.array(config.safe_region_b, dtype=float)

    def start_pose_for_seed(self, seed: int) -> np.ndarray:
        """Start pose A of an episode: ``start_pose`` plus a uniform draw in
        +- ``start_pose_spread`` from the seed's own stream (exactly A when the spread is 0)."""
        start = np.array(self.config.start_pose, dtype=float)
        spread = np.array(self.config.start_pose_spread, dtype=float)
        if not np.any(spread > 0.0):
            return start
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), START_POSE_STREAM]))
        return start + rng.uniform(-1.0, 1.0, 3) * spread

    # --- geometry -------------------------------------------------------------------------
    def pose_error(self, eta: np.ndarray) -> np.ndarray:
        """eta - eta_d with the heading error wrapped to (-pi, pi]."""
        err = np.asarray(eta, dtype=float) - self.dock_pose
        err[2] = wrap_angle(err[2])
        return err

    def dock_distance_sq(self, eta: np.ndarray) -> float:
        """||eta - eta_d||^2 (wrapped heading): the quantity compared with d and d_error."""
        return float(np.sum(self.pose_error(eta) ** 2))

    def is_docking(self, eta: np.ndarray) -> bool:
        return self.dock_distance_sq(eta) <= self.config.switch_distance

    def obstacle_constraints(self, position: np.ndarray) -> np.ndarray:
        """g_n = 1 - ||p - o_n||^2 / (r_n + r0)^2 (eq. obs_penalty); <= 0 is collision-free."""
        d2 = np.sum((self.obstacle_centers - np.asarray(position)[:2]) ** 2, axis=1)
        return 1.0 - d2 / (self.obstacle_radii + self.vessel_radius) ** 2

    def clearance_ratios(self, position: np.ndarray) -> np.ndarray:
        """||p - o_n|| / (r_n + r0): >= 1 means no collision."""
        d = np.linalg.norm(self.obstacle_centers - np.asarray(position)[:2], axis=1)
        return d / (self.obstacle_radii + self.vessel_radius)

    def in_safe_region(self, position: np.ndarray) -> bool:
        return bool(np.all(self.safe_region_a @ np.asarray(position)[:2] <= self.safe_region_b))

    def is_docked(self, eta: np.ndarray, nu: np.ndarray) -> bool:
        if self.dock_distance_sq(eta) > self.config.dock_tolerance:
            return False
        if self.config.termination == "pose_only":
            return True
        return float(np.linalg.norm(nu)) <= self.config.dock_speed_tolerance

    # --- references -------------------------------------------------------------------------
    def reference_horizon(self, s_proj: float, horizon: int) -> np.ndarray:
        """P^ref_i, i = 0..N-1: from the projection, advancing v_ref dt per step, clamped at B."""
        step = self.config.reference_speed * self.config.dt
        return self.path.point_at_arclength(s_proj + step * np.arange(horizon))


def load_scenario_config(path: str | Path | None = None) -> ScenarioConfig:
    """Load a scenario YAML; ``None`` loads the shipped default."""
    if path is None:
        path = config_path(PACKAGE_DIR, "scenario_default.yaml")
    return load_yaml(ScenarioConfig, path)
