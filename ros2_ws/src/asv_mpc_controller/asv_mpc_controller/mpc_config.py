"""MPC configuration (SPEC section 4): one frozen dataclass, the single source of defaults."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from asv_common.config_io import config_path, load_yaml, require

PACKAGE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class SolverConfig:
    """IPOPT options that matter for speed and for the sensitivity's accuracy."""

    tol: float = 1e-8
    acceptable_tol: float = 1e-6
    acceptable_iter: int = 5
    max_iter: int = 150
    # barrier parameter when warm-started from the shifted solution (measured: 1e-4 takes 0.86x
    # the CPU of 1e-3 on the same closed-loop states; 1e-5 0.89x)
    mu_init_warm: float = 1e-4
    warm_start_push: float = 1e-6  # bound push / frac of the warm-started point
    linear_solver: str = "mumps"
    # MUMPS' own row/column scaling of the KKT matrix: off (0) measured 0.89x CPU per solve
    # with the same iterations; IPOPT's defaults are 7 and 1
    mumps_scaling: int = 0
    mumps_permuting_scaling: int = 0
    mu_strategy: Literal["monotone", "adaptive"] = "monotone"
    # IPOPT's fast_step_computation: no residual check of the search direction (measured 0.85x
    # CPU per warm solve, same iterations, same solution to 2e-13)
    fast_step_computation: bool = True
    # warm-started solves first try the QDLDL interior-point solver (`interior_point`: IPOPT's
    # algorithm and tolerance with cheaper linear algebra), IPOPT takes over where it fails
    fast_path: bool = True
    # "expand": one SX graph for the whole NLP (fast evaluation, no compilation)
    print_level: int = 0
    # compile the NLP functions to C, cached in .cache/mpc_codegen (~40-60 s the first time per
    # formulation; measured 0.78x CPU per solve); without a C compiler it warns and falls back
    codegen: bool = True
    codegen_flags: str = "-O1"

    def __post_init__(self) -> None:
        require(self.tol > 0.0, "solver.tol", "must be > 0")
        require(self.acceptable_tol >= self.tol, "solver.acceptable_tol", "must be >= tol")
        require(self.max_iter >= 1, "solver.max_iter", "must be >= 1")
        require(self.mu_init_warm > 0.0, "solver.mu_init_warm", "must be > 0")
        require(0.0 < self.warm_start_push < 0.5, "solver.warm_start_push", "must be in (0, 0.5)")


@dataclass(frozen=True)
class MpcConfig:
    horizon: int = 60  # N
    # "cartesian": azimuth thrust as body-frame components (f_x, f_y) with ||f|| <= f_max and a
    # smooth forbidden-sector constraint (default: removes the parked-azimuth trap, same physics);
    # "polar": the paper's literal (f, alpha) inputs.
    action_coordinates: Literal["cartesian", "polar"] = "cartesian"
    # "measured": theta_d / (||eta_k - eta_d||^2 + delta) with the measured pose (default, the
    # paper's stated intent); "predicted": the literal eta_N in the denominator.
    terminal_denominator: Literal["measured", "predicted"] = "measured"
    slack_weights: tuple[float, float, float] = (1.0, 5.0, 5.0)  # omega
    terminal_slack_weights: tuple[float, float, float] = (1.0, 5.0, 5.0)  # omega_f
    delta: float = 1e-3
    force_scale: float = 100.0  # decision variables are f / force_scale (N)
    # Cartesian only: box on each component = box_factor * f_max (wider than the disc, SPEC)
    box_factor: float = 1.1
    # Cartesian only: xi is evaluated on f / sqrt(||f||^2 + direction_epsilon^2) (N)
    direction_epsilon: float = 5.0
    # Cartesian only: smoothing of ||f|| in the forbidden-sector constraint (N)
    sector_epsilon: float = 1.0
    # weight of sum_i ||f_i / f_max||^2 in the MPC cost (0 = paper). The thrust allocation has a
    # 2-D null space that the paper's cost fixes only through xi; this tiny term makes it
    # well-posed (measured: IPOPT iterations median 35 -> 17 on the same closed loop).
    input_regularization: float = 0.01
    # weight of sum_i ||(u_i - u_(i-1)) / f_max||^2, u_(-1) the input applied at the previous
    # step (0 = paper): ties consecutive solves together against switching between local minima
    input_rate_regularization: float = 0.0
    # initial guess of the first solve of an episode: rollout with these forces (N), alpha = 0
    initial_guess_force: tuple[float, float, float] = (0.0, 50.0, 50.0)
    solver: SolverConfig = field(default_factory=SolverConfig)

    def __post_init__(self) -> None:
        require(self.horizon >= 2, "horizon", "must be >= 2")
        require(self.input_regularization >= 0.0, "input_regularization", "must be >= 0")
        require(self.input_rate_regularization >= 0.0, "input_rate_regularization", "must be >= 0")
        require(self.delta > 0.0, "delta", "must be > 0")
        require(self.force_scale > 0.0, "force_scale", "must be > 0")
        require(self.box_factor >= 1.0, "box_factor", "must be >= 1")
        require(self.direction_epsilon > 0.0, "direction_epsilon", "must be > 0")
        require(self.sector_epsilon > 0.0, "sector_epsilon", "must be > 0")
        require(all(w >= 0 for w in self.slack_weights), "slack_weights", "must be >= 0")
        require(
            all(w >= 0 for w in self.terminal_slack_weights),
            "terminal_slack_weights",
            "must be >= 0",
        )


def load_mpc_config(path: str | Path | None = None) -> MpcConfig:
    if path is None:
        path = config_path(PACKAGE_DIR, "mpc_default.yaml")
    return load_yaml(MpcConfig, path)
