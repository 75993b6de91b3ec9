"""Cosine of the finite-difference estimator against the truth, by resampling measured rows.

The per-seed central differences of one truth run (``asv_learner.gradient_truth --json``, its
``per_seed`` rows: each row is one seed's 14 central differences at h, i.e. 14 pairs of
episodes) are what a ``finite_difference`` batch measures, one pair at a time. A batch of P
pairs allocated n_i per entry (``asv_learner.estimators.allocate_pairs``) is drawn here from
those rows (with replacement, per entry) and scored against another truth (other seeds), with
equal shares and with the allocation weighted by each entry's spread. No episode is run.

    .venv/bin/python benchmarks/fd_allocation_bootstrap.py --rows fd_s8-15.json \\
        --truth fd_s0-7.json --pairs 14 20 24 36 48
"""

from __future__ import annotations

import argparse

import numpy as np

from asv_learner.estimators import DEFAULT_ALLOCATION, allocate_pairs
from asv_learner.gradient_truth import FiniteDifferenceGradient, agreement


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", required=True, help="truth JSON whose per-seed rows are drawn")
    ap.add_argument("--truth", required=True, help="truth JSON to score against (other seeds)")
    ap.add_argument("--pairs", type=int, nargs="+", default=[14, 20, 24, 36, 48])
    ap.add_argument("--draws", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows_truth = FiniteDifferenceGradient.load(args.rows)
    truth = FiniteDifferenceGradient.load(args.truth)
    if set(rows_truth.seeds) & set(truth.seeds):
        raise SystemExit("the rows and the truth share seeds: not an independent check")
    rows = np.asarray(rows_truth.per_seed)
    spread = rows.std(axis=0, ddof=1)
    rng = np.random.default_rng(args.seed)
    print(f"rows: {len(rows)} seeds {list(rows_truth.seeds)}; truth: seeds {list(truth.seeds)}")
    print(f"per-seed spread of the rows: {np.round(spread, 1).tolist()}")
    for pairs in args.pairs:
        for name, weights in (
            ("equal shares", np.ones(rows.shape[1])),
            ("allocated by the rows' spread", spread),
            ("allocated by DEFAULT_ALLOCATION", np.asarray(DEFAULT_ALLOCATION, dtype=float)),
        ):
            n = allocate_pairs(pairs, weights)
            scores = []
            for _ in range(args.draws):
                g = np.array(
                    [rows[rng.integers(0, len(rows), k), i].mean() for i, k in enumerate(n)]
                )
                scores.append(agreement(g, truth).cosine)
            c = np.asarray(scores)
            print(
                f"P = {pairs:3d} ({2 * pairs} episodes), {name:32s}: median cosine "
                f"{np.median(c):+.2f}, share >= 0.5 {np.mean(c >= 0.5):.2f}, "
                f"3 of 3 >= 0.5 {np.mean(c >= 0.5) ** 3:.2f}  (n = {n.tolist()})",
                flush=True,
            )


if __name__ == "__main__":
    main()
