"""How smooth is J(theta)? J along a line through theta_0 in one entry, per solver setting.

Closed-loop episodes (ROS-free, exploration off) at theta_0 with one entry moved over a grid of
normalised offsets z (theta = theta_0 + z * scale), on the same disturbance seeds. Prints J per
point and seed, the mean, and a roughness figure: the RMS of the second difference of the mean
J along the grid (a smooth J has a small one).

    .venv/bin/python benchmarks/j_smoothness.py --entry theta_g --seeds 0 1
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from asv_learner.rollout import EpisodeSpec, ParallelRunner, RolloutSetup
from asv_mpc_controller.theta import THETA, THETA_0, THETA_SCALE


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--entry", default="theta_g", help="a theta label, e.g. theta_g, theta_l[1]")
    ap.add_argument(
        "--offsets", type=float, nargs="+", default=[-0.08, -0.04, -0.02, 0.0, 0.02, 0.04, 0.08]
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    i = THETA.labels().index(args.entry)
    specs = []
    for z in args.offsets:
        theta = THETA_0.copy()
        theta[i] += z * THETA_SCALE[i]
        specs += [EpisodeSpec(tuple(theta), s) for s in args.seeds]
    started = time.perf_counter()
    with ParallelRunner(RolloutSetup(), args.workers) as runner:
        out = runner.run_many(specs)
    costs = np.array([o.cost for o in out]).reshape(len(args.offsets), len(args.seeds))
    mean = costs.mean(axis=1)
    rough = float(np.sqrt(np.mean(np.diff(mean, 2) ** 2))) if mean.size > 2 else float("nan")
    print(f"{args.entry} offsets z -> J per seed {args.seeds} (mean)")
    for z, row, m in zip(args.offsets, costs, mean, strict=True):
        value = THETA_0[i] + z * THETA_SCALE[i]
        print(f"  z={z:+.3f} ({args.entry}={value:.4g}): {np.round(row, 1).tolist()} ({m:.1f})")
    print(
        f"  roughness (RMS 2nd difference of mean J) {rough:.1f}; "
        f"{time.perf_counter() - started:.0f} s"
    )


if __name__ == "__main__":
    main()
