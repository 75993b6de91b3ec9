"""The gradient truth: central finite differences of J in theta's normalised coordinates.

    dJ/dz_i ~= mean_s [J(theta + h s_i e_i, s) - J(theta - h s_i e_i, s)] / (2 h)

over S disturbance seeds with common random numbers (both sides of a difference run the same
seed, exploration off), z = (theta - theta_0) / scale (``asv_mpc_controller.theta``), so every
entry is a step of the same relative size. Per entry the standard error is the spread of the
per-seed differences / sqrt(S). J(theta) sits on a few discrete closed-loop branches (a small
change of theta moves an episode to another branch, J jumps by tens), so the step h must be
large (default 0.2, i.e. 20 % of each entry's scale) and S >= 8: small steps measure noise.

:func:`agreement` judges any gradient estimate against it: cosine, and the sign agreement on
the entries whose difference is significant (|g| > 2 SE).

    ./asv run asv_learner.gradient_truth --seeds 0 1 2 3 4 5 6 7 --json fd.json
    ros2 run asv_learner gradient_truth --seeds 0 1 2 3     # with a ROS 2 install (colcon)

Progress: a bar over the S x (1 + 2 n) episodes on stderr (``--no-progress``: none).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from asv_learner.progress_bar import NO_PROGRESS_HELP, episode_progress
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec, ParallelRunner, RolloutSetup
from asv_mpc_controller.theta import (
    DEFAULT_COORDINATES,
    THETA,
    THETA_0,
    ThetaCoordinates,
    validate_theta,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class FiniteDifferenceGradient:
    """dJ/dz at theta by central differences over ``seeds`` (see the module docstring)."""

    theta: FloatArray
    step: float  # h in normalised units
    seeds: tuple[int, ...]
    per_seed: FloatArray  # (S, n) central difference of each seed
    center_costs: FloatArray  # (S,) J(theta, s)
    safe_fraction: float  # share of all the episodes that docked safely

    @property
    def gradient(self) -> FloatArray:
        return self.per_seed.mean(axis=0)

    @property
    def standard_error(self) -> FloatArray:
        s = len(self.seeds)
        return (
            self.per_seed.std(axis=0, ddof=1) / np.sqrt(s)
            if s > 1
            else np.full_like(self.gradient, np.inf)
        )

    @property
    def significant(self) -> NDArray[np.bool_]:
        """Entries whose difference is larger than twice its standard error."""
        return np.abs(self.gradient) > 2.0 * self.standard_error

    def to_dict(self) -> dict[str, Any]:
        return {
            "theta": self.theta.tolist(),
            "step": self.step,
            "seeds": list(self.seeds),
            "labels": THETA.labels(),
            "gradient": self.gradient.tolist(),
            "standard_error": self.standard_error.tolist(),
            "significant": self.significant.tolist(),
            "per_seed": self.per_seed.tolist(),
            "center_costs": self.center_costs.tolist(),
            "safe_fraction": self.safe_fraction,
        }

    @classmethod
    def load(cls, path: str | Path) -> FiniteDifferenceGradient:
        """A truth written by ``--json``."""
        with open(path) as fh:
            return cls.from_dict(json.load(fh))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FiniteDifferenceGradient:
        return cls(
            theta=np.asarray(data["theta"], dtype=float),
            step=float(data["step"]),
            seeds=tuple(int(s) for s in data["seeds"]),
            per_seed=np.asarray(data["per_seed"], dtype=float),
            center_costs=np.asarray(data["center_costs"], dtype=float),
            safe_fraction=float(data["safe_fraction"]),
        )


def _sides(
    theta: FloatArray, i: int, step: float, coordinates: ThetaCoordinates
) -> tuple[FloatArray, FloatArray, float]:
    """theta -/+ h e_i in normalised units, kept inside the box; the distance between them (z)."""
    d = np.zeros_like(theta)
    d[i] = step
    lo, hi = coordinates.moved(theta, -d), coordinates.moved(theta, d)
    return lo, hi, float(coordinates.distance(hi, lo)[i])


def finite_difference_specs(
    theta: ArrayLike,
    seeds: Sequence[int],
    step: float,
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
) -> list[EpisodeSpec]:
    """The episodes of one finite-difference gradient: per seed J(theta), then per entry the
    lower and the upper side."""
    t = validate_theta(theta)
    specs = []
    for s in seeds:
        specs.append(EpisodeSpec(tuple(t), int(s), tag=f"seed {s} center"))
        for i, label in enumerate(THETA.labels()):
            lo, hi, _ = _sides(t, i, step, coordinates)
            specs.append(EpisodeSpec(tuple(lo), int(s), tag=f"seed {s} {label} -"))
            specs.append(EpisodeSpec(tuple(hi), int(s), tag=f"seed {s} {label} +"))
    return specs


def finite_difference_from_outcomes(
    theta: ArrayLike,
    seeds: Sequence[int],
    step: float,
    outcomes: Sequence[EpisodeOutcome],
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
) -> FiniteDifferenceGradient:
    t = validate_theta(theta)
    n = t.size
    per = 1 + 2 * n
    if len(outcomes) != per * len(seeds):
        raise ValueError(f"expected {per * len(seeds)} outcomes, got {len(outcomes)}")
    diffs = np.zeros((len(seeds), n))
    center = np.zeros(len(seeds))
    for k in range(len(seeds)):
        block = outcomes[k * per : (k + 1) * per]
        center[k] = block[0].cost
        for i in range(n):
            _, _, dist = _sides(t, i, step, coordinates)
            diffs[k, i] = (block[2 + 2 * i].cost - block[1 + 2 * i].cost) / dist
    safe = float(np.mean([o.safe for o in outcomes]))
    return FiniteDifferenceGradient(
        t, float(step), tuple(int(s) for s in seeds), diffs, center, safe
    )


def merge(parts: Sequence[FiniteDifferenceGradient]) -> FiniteDifferenceGradient:
    """One truth over the seeds of several (same theta and step, disjoint seeds)."""
    first = parts[0]
    seeds = [s for p in parts for s in p.seeds]
    if len(set(seeds)) != len(seeds):
        raise ValueError("the parts share seeds")
    for p in parts[1:]:
        if p.step != first.step or not np.array_equal(p.theta, first.theta):
            raise ValueError("the parts differ in theta or step")
    n = sum(len(p.seeds) for p in parts)
    safe = sum(p.safe_fraction * len(p.seeds) for p in parts) / n
    return FiniteDifferenceGradient(
        first.theta,
        first.step,
        tuple(seeds),
        np.vstack([p.per_seed for p in parts]),
        np.concatenate([p.center_costs for p in parts]),
        safe,
    )


def finite_difference_gradient(
    runner: Any,
    theta: ArrayLike,
    seeds: Sequence[int],
    step: float = 0.2,
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
) -> FiniteDifferenceGradient:
    """Run the episodes (``runner.run_many``) and return the finite-difference gradient in
    ``coordinates`` (the runner's vessel's: ``RolloutSetup.coordinates()``)."""
    specs = finite_difference_specs(theta, seeds, step, coordinates)
    outcomes = runner.run_many(specs)
    return finite_difference_from_outcomes(theta, seeds, step, outcomes, coordinates)


@dataclass(frozen=True)
class Agreement:
    """How an estimate compares with the finite-difference truth."""

    cosine: float
    sign_agreement: float  # share of the significant entries with the truth's sign
    significant: tuple[str, ...]
    wrong_sign: tuple[str, ...]
    norm_ratio: float  # ||estimate|| / ||truth||

    def to_dict(self) -> dict[str, Any]:
        return {
            "cosine": self.cosine,
            "sign_agreement": self.sign_agreement,
            "significant": list(self.significant),
            "wrong_sign": list(self.wrong_sign),
            "norm_ratio": self.norm_ratio,
        }


def cosine(a: ArrayLike, b: ArrayLike) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    return float(a @ b / (na * nb)) if na > 0 and nb > 0 else float("nan")


def agreement(estimate_z: ArrayLike, truth: FiniteDifferenceGradient) -> Agreement:
    """Cosine and sign agreement of a gradient estimate (normalised coordinates, dJ/dz)."""
    est = np.asarray(estimate_z, dtype=float)
    g = truth.gradient
    labels = THETA.labels()
    sig = np.flatnonzero(truth.significant)
    wrong = [labels[i] for i in sig if np.sign(est[i]) != np.sign(g[i])]
    return Agreement(
        cosine=cosine(est, g),
        sign_agreement=1.0 - len(wrong) / len(sig) if sig.size else float("nan"),
        significant=tuple(labels[i] for i in sig),
        wrong_sign=tuple(wrong),
        norm_ratio=float(np.linalg.norm(est) / np.linalg.norm(g)),
    )


def format_table(fd: FiniteDifferenceGradient) -> str:
    lines = [f"{'entry':<14} {'theta':>10} {'dJ/dz':>10} {'SE':>8}  significant"]
    for i, label in enumerate(THETA.labels()):
        lines.append(
            f"{label:<14} {fd.theta[i]:>10.4g} {fd.gradient[i]:>10.1f} "
            f"{fd.standard_error[i]:>8.1f}  {'yes' if fd.significant[i] else ''}"
        )
    lines.append(
        f"||grad|| = {np.linalg.norm(fd.gradient):.1f}, ||SE|| = "
        f"{np.linalg.norm(fd.standard_error):.1f}; J(theta) per seed "
        f"{np.round(fd.center_costs, 1).tolist()} (mean {fd.center_costs.mean():.1f}); "
        f"{fd.safe_fraction:.0%} of the episodes docked safely"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    ap.add_argument("--step", type=float, default=0.2, help="h in normalised units (0.2)")
    ap.add_argument("--theta", type=float, nargs=THETA.size, default=None, help="default theta_0")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--vessel", default=None, help="vessel YAML (default: the shipped one)")
    ap.add_argument("--json", default=None, help="write the result here")
    ap.add_argument(
        "--merge", nargs="+", default=None, metavar="JSON", help="merge earlier results, run none"
    )
    ap.add_argument("--no-progress", action="store_true", help=NO_PROGRESS_HELP)
    args = ap.parse_args(argv)
    if args.merge:
        fd = merge([FiniteDifferenceGradient.load(path) for path in args.merge])
        print(format_table(fd))
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(fd.to_dict(), fh, indent=1)
        return 0
    theta = THETA_0 if args.theta is None else np.asarray(args.theta, dtype=float)
    setup = RolloutSetup(vessel_file=args.vessel, scenario_file=args.scenario)
    started = time.perf_counter()
    n_ep = len(args.seeds) * (1 + 2 * THETA.size)
    with (
        ParallelRunner(setup, args.workers) as runner,
        episode_progress(runner, n_ep, "finite differences", enabled=not args.no_progress),
    ):
        fd = finite_difference_gradient(runner, theta, args.seeds, args.step, setup.coordinates())
    print(format_table(fd))
    print(f"{n_ep} episodes in {time.perf_counter() - started:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(fd.to_dict(), fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
