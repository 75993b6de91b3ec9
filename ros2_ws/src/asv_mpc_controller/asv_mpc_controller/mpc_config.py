"""MPC configuration (docs/design.md §4): one frozen dataclass, the single source of defaults.

Force constants are fractions of the vessel's f_max, resolved per vessel by
``force_constants`` (so a vessel file drops in whatever its size)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from asv_common.config_io import ConfigError, config_path, from_mapping, read_yaml_mapping, require
from asv_model.vessel import VesselConfig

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
    # The force constants are fractions of the vessel's forces (`force_constants` resolves
    # them in N for a vessel; the values are the former newton constants of the default
    # vessel, whose azimuths have f_max = 200 N, so its NLP is unchanged):
    # decision variables are f / force_scale, force_scale = this x the vessel's characteristic
    # force (its largest thruster f_max): 0.5 x 200 N = 100 N on the default vessel
    force_scale_fraction: float = 0.5
    # Cartesian only: box on each component = box_factor * f_max (wider than the disc; see
    # docs/design.md §4)
    box_factor: float = 1.1
    # Cartesian only: xi is evaluated on f / sqrt(||f||^2 + eps^2), eps = this x the azimuth's
    # f_max (0.025 x 200 N = 5 N on the default vessel)
    direction_epsilon_fraction: float = 0.025
    # Cartesian only: smoothing of ||f|| in the forbidden-sector constraint, this x the
    # azimuth's f_max (0.005 x 200 N = 1 N on the default vessel)
    sector_epsilon_fraction: float = 0.005
    # weight of sum_i ||f_i / f_max||^2 in the MPC cost (0 = paper). The thrust allocation has a
    # 2-D null space that the paper's cost fixes only through xi; this tiny term makes it
    # well-posed (measured: IPOPT iterations median 35 -> 17 on the same closed loop).
    input_regularization: float = 0.01
    # weight of sum_i ||(u_i - u_(i-1)) / f_max||^2, u_(-1) the input applied at the previous
    # step (0 = paper): ties consecutive solves together against switching between local minima
    input_rate_regularization: float = 0.0
    # initial guess of the first solve of an episode: rollout with these forces, per thruster
    # a fraction of its f_max (0.25 x 200 N = 50 N on the default vessel), alpha = 0
    initial_guess_force_fraction: tuple[float, ...] = (0.0, 0.25, 0.25)
    solver: SolverConfig = field(default_factory=SolverConfig)

    def __post_init__(self) -> None:
        require(self.horizon >= 2, "horizon", "must be >= 2")
        require(self.input_regularization >= 0.0, "input_regularization", "must be >= 0")
        require(self.input_rate_regularization >= 0.0, "input_rate_regularization", "must be >= 0")
        require(self.delta > 0.0, "delta", "must be > 0")
        require(self.force_scale_fraction > 0.0, "force_scale_fraction", "must be > 0")
        require(self.box_factor >= 1.0, "box_factor", "must be >= 1")
        require(self.direction_epsilon_fraction > 0.0, "direction_epsilon_fraction", "must be > 0")
        require(self.sector_epsilon_fraction > 0.0, "sector_epsilon_fraction", "must be > 0")
        require(
            all(-1.0 <= f <= 1.0 for f in self.initial_guess_force_fraction),
            "initial_guess_force_fraction",
            "each must be in [-1, 1] (a fraction of the thruster's f_max)",
        )
        require(all(w >= 0 for w in self.slack_weights), "slack_weights", "must be >= 0")
        require(
            all(w >= 0 for w in self.terminal_slack_weights),
            "terminal_slack_weights",
            "must be >= 0",
        )


@dataclass(frozen=True)
class ForceConstants:
    """MpcConfig's force fractions resolved in newtons for one vessel (per-thruster tuples in
    the vessel's thruster order; the epsilons matter for azimuths only)."""

    characteristic_force: float  # the vessel's largest thruster f_max (N)
    force_scale: float  # decision variables are f / force_scale (N)
    direction_epsilon: tuple[float, ...]  # (N)
    sector_epsilon: tuple[float, ...]  # (N)
    initial_guess_force: tuple[float, ...]  # (N)


def force_constants(config: MpcConfig, vessel: VesselConfig) -> ForceConstants:
    """The MPC's force constants for ``vessel``: each fraction of MpcConfig times the relevant
    f_max (the default vessel gets exactly the former constants 100, 5, 1 and (0, 50, 50) N)."""
    f_max = tuple(t.f_max for t in vessel.thrusters)
    guess = config.initial_guess_force_fraction
    require(
        len(guess) == len(f_max),
        "initial_guess_force_fraction",
        f"needs one fraction per thruster of vessel {vessel.name!r} ({len(f_max)})",
    )
    characteristic = max(f_max)
    require(characteristic > 0.0, "force_scale_fraction", "the vessel has no positive f_max")
    return ForceConstants(
        characteristic_force=characteristic,
        force_scale=config.force_scale_fraction * characteristic,
        direction_epsilon=tuple(config.direction_epsilon_fraction * f for f in f_max),
        sector_epsilon=tuple(config.sector_epsilon_fraction * f for f in f_max),
        initial_guess_force=tuple(g * f for g, f in zip(guess, f_max, strict=True)),
    )


#: Fields of earlier versions (absolute newtons, tuned to the default vessel) -> what replaces
#: them; a mapping that still has one is refused with this message.
RETIRED_FIELDS: dict[str, str] = {
    "force_scale": "force_scale_fraction (x the vessel's largest f_max; 0.5 = 100 N on the "
    "default vessel)",
    "direction_epsilon": "direction_epsilon_fraction (x the azimuth's f_max; 0.025 = 5 N on "
    "the default vessel)",
    "sector_epsilon": "sector_epsilon_fraction (x the azimuth's f_max; 0.005 = 1 N on the "
    "default vessel)",
    "initial_guess_force": "initial_guess_force_fraction (x each thruster's f_max; "
    "[0, 0.25, 0.25] = [0, 50, 50] N on the default vessel)",
}


#: Removed solver options -> why; a mapping that still sets one is refused with this message.
REMOVED_SOLVER_FIELDS: dict[str, str] = {
    "fast_path": "the interior-point fast path is removed, IPOPT solves every step: measured "
    "1.14x faster per solve than IPOPT alone (bar 1.5x) and on IPOPT's optimum on 93 % of the "
    "steps (docs/benchmarks.md, 'The fast path, removed')",
}


def mpc_config_from_mapping(data: Mapping[str, Any]) -> MpcConfig:
    """MpcConfig from a (YAML-loaded) mapping; a retired newton field raises ConfigError
    naming the field that replaces it, a removed solver option one saying why."""
    retired = [name for name in RETIRED_FIELDS if isinstance(data, Mapping) and name in data]
    if retired:
        name = retired[0]
        raise ConfigError(
            f"{name}: no longer a field (it was in N for one vessel); use {RETIRED_FIELDS[name]}"
        )
    solver = data.get("solver") if isinstance(data, Mapping) else None
    removed = [n for n in REMOVED_SOLVER_FIELDS if isinstance(solver, Mapping) and n in solver]
    if removed:
        name = removed[0]
        raise ConfigError(f"solver.{name}: no longer an option: {REMOVED_SOLVER_FIELDS[name]}")
    return from_mapping(MpcConfig, data)


def load_mpc_config(path: str | Path | None = None) -> MpcConfig:
    """Load an MPC YAML; ``None`` loads the shipped default. Errors name the file and field."""
    if path is None:
        path = config_path(PACKAGE_DIR, "mpc_default.yaml")
    try:
        return mpc_config_from_mapping(read_yaml_mapping(path))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
