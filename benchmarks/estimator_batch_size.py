"""Cosine with the finite-difference truth against the batch size, from stored batches.

Reads the JSON of ``benchmarks/gradient_estimators.py --json`` for a parameter-space run with
many pairs (each batch keeps every pair's own estimate, ``details.pair_contributions``) and
scores sub-batches of P pairs drawn without replacement from each stored batch, so one large
run gives the whole curve without new episodes. Per P: the cosine of the full-size batches,
and over ``--draws`` sub-batches of each batch the median cosine and the share >= the bar.
Sub-batches of one batch are not independent of each other (they share pairs): the figure
for P close to the stored size is the stored batches' own cosine, nothing more.

Besides the mean of the pairs (the learner's estimate) it scores robust combinations of the
same pairs, to see whether the heavy tail of the pair differences (an episode that leaves S
moves J by hundreds) is what costs the agreement:

- ``winsorised``: each pair's difference J+ - J- clipped at k times the batch's median
  absolute difference (k = ``--clip``) before averaging;
- ``trimmed``: the pairs whose |J+ - J-| is in the top ``--trim`` share dropped.

    .venv/bin/python benchmarks/estimator_batch_size.py --truth fd.json --batches run.json
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from asv_learner.gradient_truth import FiniteDifferenceGradient, cosine

FloatArray = NDArray[np.float64]
Combiner = Callable[[FloatArray], FloatArray]


def mean_of_pairs(contributions: FloatArray) -> FloatArray:
    return contributions.mean(axis=0)


def winsorised(k: float) -> Combiner:
    """Clip each pair's difference at k * median |difference|; the direction stays."""

    def combine(contributions: FloatArray) -> FloatArray:
        # a pair's contribution is (J+ - J-) * dz / ||dz||^2 * n: its size is |J+ - J-| * c
        size = np.linalg.norm(contributions, axis=1)
        limit = k * np.median(size)
        factor = np.where(size > limit, limit / np.maximum(size, 1e-300), 1.0)
        return (contributions * factor[:, None]).mean(axis=0)

    return combine


def trimmed(share: float) -> Combiner:
    """Drop the pairs with the largest |J+ - J-| (the top ``share``)."""

    def combine(contributions: FloatArray) -> FloatArray:
        size = np.linalg.norm(contributions, axis=1)
        keep = max(1, int(round(len(size) * (1.0 - share))))
        return contributions[np.argsort(size)[:keep]].mean(axis=0)

    return combine


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--truth", required=True, help="JSON of asv_learner.gradient_truth")
    ap.add_argument("--batches", required=True, help="JSON of benchmarks/gradient_estimators.py")
    ap.add_argument("--pairs", type=int, nargs="+", default=[6, 12, 25, 50, 75])
    ap.add_argument("--draws", type=int, default=400)
    ap.add_argument("--bar", type=float, default=0.5)
    ap.add_argument("--clip", type=float, default=3.0)
    ap.add_argument("--trim", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0, help="of the sub-batch draws")
    args = ap.parse_args()

    truth = FiniteDifferenceGradient.load(args.truth)
    with open(args.batches) as fh:
        run = json.load(fh)
    stored = [np.asarray(b["details"]["pair_contributions"], dtype=float) for b in run["batches"]]
    sizes = sorted({len(c) for c in stored})
    combiners: dict[str, Combiner] = {
        "mean": mean_of_pairs,
        f"winsorised k={args.clip:g}": winsorised(args.clip),
        f"trimmed {args.trim:.0%}": trimmed(args.trim),
    }
    g = truth.gradient
    print(
        f"{run['estimator']}: {len(stored)} batches of {sizes} pairs; truth {args.truth} "
        f"({len(truth.seeds)} seeds, ||g|| {np.linalg.norm(g):.1f}, "
        f"||SE|| {np.linalg.norm(truth.standard_error):.1f})"
    )
    rng = np.random.default_rng(args.seed)
    print(
        f"{'combination':<16} {'pairs':>5} {'episodes':>8}  per batch: median cosine (share >= bar)"
    )
    for name, combine in combiners.items():
        full = [cosine(combine(c), g) for c in stored]
        for p in args.pairs:
            cells = []
            for c in stored:
                if p > len(c):
                    cells.append("-")
                    continue
                cos = [
                    cosine(combine(c[rng.choice(len(c), size=p, replace=False)]), g)
                    for _ in range(args.draws)
                ]
                cells.append(f"{np.median(cos):+.2f} ({np.mean(np.array(cos) >= args.bar):.0%})")
            print(f"{name:<16} {p:>5} {2 * p:>8}  " + "  ".join(cells))
        print(
            f"{name:<16} {min(sizes):>5} {2 * min(sizes):>8}  the stored batches: "
            + ", ".join(f"{x:+.2f}" for x in full)
        )


if __name__ == "__main__":
    main()
