"""Gradient estimators against the finite-difference truth (ROS-free, the learner's own core).

Reads a truth computed by ``python -m asv_learner.gradient_truth --json FD.json`` at the same
theta, runs B independent batches of an estimator (each its own base seed, so its episodes'
disturbance seeds are disjoint from the truth's and from the other batches'), and prints per
batch the cosine with the truth, the sign agreement on the truth's significant entries, the
norm ratio and the batch's mean J, then the cosine between the batches' estimates.

    .venv/bin/python benchmarks/gradient_estimators.py --truth fd.json parameter_space --pairs 6
    .venv/bin/python benchmarks/gradient_estimators.py --truth fd.json lstd_dpg --episodes 10 \
        --space physical --correlation-time 10
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import numpy as np
from estimator_cli import add_estimator_arguments, estimator_from_args

from asv_learner.gradient_truth import FiniteDifferenceGradient, agreement, cosine
from asv_learner.rollout import ParallelRunner, RolloutSetup


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--truth", required=True, help="JSON of asv_learner.gradient_truth")
    ap.add_argument("--batches", type=int, default=3)
    ap.add_argument("--base-seed", type=int, default=1000, help="batch b uses base seed + b")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument(
        "--rescore",
        default=None,
        help="a JSON this script wrote: score its stored estimates against --truth, run nothing",
    )
    add_estimator_arguments(ap, required=False)
    args = ap.parse_args()

    truth = FiniteDifferenceGradient.load(args.truth)
    if args.rescore:
        with open(args.rescore) as fh:
            done = json.load(fh)
        scores = [agreement(r["estimate"], truth) for r in done["batches"]]
        print(
            f"{done['estimator']}\nagainst {args.truth} ({len(truth.seeds)} seeds): cosine "
            f"{[round(a.cosine, 2) for a in scores]}, signs "
            f"{[round(a.sign_agreement, 2) for a in scores]} of {len(scores[0].significant)}"
        )
        return
    if args.estimator is None:
        ap.error("an estimator (parameter_space or lstd_dpg), or --rescore")
    estimator = estimator_from_args(args)
    print(f"estimator {estimator}")
    estimates, rows = [], []
    with ParallelRunner(RolloutSetup(), args.workers) as runner:
        for b in range(args.batches):
            base = args.base_seed + b
            specs = estimator.plan(truth.theta, 1, base)
            overlap = {s.seed for s in specs} & set(truth.seeds)
            if overlap:
                raise SystemExit(f"batch {b}: seeds {sorted(overlap)} are also the truth's")
            started = time.perf_counter()
            outcomes = runner.run_many(specs)
            est = estimator.estimate(truth.theta, specs, outcomes)
            agr = agreement(est.gradient, truth)
            estimates.append(est.gradient)
            unsafe = sum(not o.safe for o in outcomes)
            xi = np.mean([o.singularity_cost for o in outcomes])
            rows.append(
                {
                    "batch": b,
                    "base_seed": base,
                    **agr.to_dict(),
                    "J": est.batch_cost,
                    "estimate": est.gradient.tolist(),
                    "details": est.details,
                    "unsafe": unsafe,
                }
            )
            if args.json:  # after every batch: a long run stopped early keeps what it did
                with open(args.json, "w") as fh:
                    json.dump({"estimator": str(estimator), "batches": rows}, fh, indent=1)
            print(
                f"batch {b} (base seed {base}, {len(specs)} episodes, "
                f"{time.perf_counter() - started:.0f} s): cosine {agr.cosine:+.2f}, signs "
                f"{agr.sign_agreement:.0%} of {len(agr.significant)} significant "
                f"(wrong: {', '.join(agr.wrong_sign) or '-'}), norm ratio {agr.norm_ratio:.2f}, "
                f"batch J {est.batch_cost:.1f}, mean sum xi {xi:.1f}, unsafe {unsafe}",
                flush=True,
            )
    pairs = [cosine(a, b) for a, b in itertools.combinations(estimates, 2)]
    mean_cos = np.mean([r["cosine"] for r in rows])
    print(
        f"cosine with the truth: {[round(r['cosine'], 2) for r in rows]} (mean {mean_cos:.2f}); "
        f"between batches: {[round(c, 2) for c in pairs]}"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {"estimator": str(estimator), "batches": rows, "between": pairs}, fh, indent=1
            )


if __name__ == "__main__":
    main()
