"""The estimator sub-commands the learning benchmarks share (parameter_space /
finite_difference / lstd_dpg)."""

from __future__ import annotations

import argparse

from asv_learner.estimators import (
    FiniteDifferenceEstimator,
    LstdDpgEstimator,
    ParameterSpaceEstimator,
)
from asv_mpc_controller.exploration import ExplorationConfig


def add_estimator_arguments(ap: argparse.ArgumentParser, required: bool = True) -> None:
    sub = ap.add_subparsers(dest="estimator", required=required)
    ps = sub.add_parser("parameter_space")
    ps.add_argument("--pairs", type=int, default=6)
    ps.add_argument("--sigma", type=float, default=0.1)
    ps.add_argument("--gaussian", action="store_true", help="iid directions, not orthogonal")
    fd = sub.add_parser("finite_difference")
    fd.add_argument("--pairs", type=int, default=FiniteDifferenceEstimator.pairs)
    fd.add_argument("--step", type=float, default=FiniteDifferenceEstimator.step)
    fd.add_argument("--uniform", action="store_true", help="the same weight for every entry")
    ld = sub.add_parser("lstd_dpg")
    ld.add_argument("--episodes", type=int, default=10)
    ld.add_argument("--space", choices=("physical", "action"), default="physical")
    ld.add_argument("--std-fraction", type=float, default=0.05)
    ld.add_argument("--angle-std", type=float, default=0.05)
    ld.add_argument("--correlation-time", type=float, default=0.0)
    ld.add_argument("--relative-ridge", type=float, default=0.0, help="w in normalised theta")


def estimator_from_args(
    args: argparse.Namespace,
) -> ParameterSpaceEstimator | FiniteDifferenceEstimator | LstdDpgEstimator:
    if args.estimator == "finite_difference":
        weights = (1.0,) * 14 if args.uniform else FiniteDifferenceEstimator.allocation
        return FiniteDifferenceEstimator(pairs=args.pairs, step=args.step, allocation=weights)
    if args.estimator == "parameter_space":
        return ParameterSpaceEstimator(
            pairs=args.pairs, sigma=args.sigma, orthogonal=not args.gaussian
        )
    exploration = ExplorationConfig(
        enabled=True,
        space=args.space,
        std_fraction=args.std_fraction,
        angle_std=args.angle_std,
        correlation_time=args.correlation_time,
    )
    return LstdDpgEstimator(
        episodes=args.episodes, exploration=exploration, relative_ridge=args.relative_ridge
    )
