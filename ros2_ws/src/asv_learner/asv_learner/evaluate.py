"""Judge a learned theta on held-out seeds: J of theta_0 and of the learned theta (ROS-free,
exploration off, the same closed loop the nodes run), with the safety figures.

    ./asv run asv_learner.evaluate runs/<run>            # the run's checkpoint and config
    ./asv run asv_learner.evaluate --theta V x14 --seeds 8
    ros2 run asv_learner evaluate runs/<run>                 # with a ROS 2 install (colcon)

Progress: a bar over the 2 x seeds episodes on stderr (``--no-progress``: none).

The held-out seeds are a stream of the run's base seed (``asv_learner.seed``) that neither its
training batches nor its per-update evaluation draw from; the scenario is the run's own copy.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from asv_common.config_io import params_file_section
from asv_learner.checkpoint import load_checkpoint
from asv_learner.experiment import heldout_comparison
from asv_learner.progress_bar import NO_PROGRESS_HELP, episode_progress
from asv_learner.rollout import ParallelRunner, RolloutSetup
from asv_mpc_controller.theta import THETA, THETA_0


def _run_settings(run: Path) -> tuple[np.ndarray, int, str | None]:
    """theta, the learner's base seed and the scenario file of a run folder."""
    import yaml

    ckpt = load_checkpoint(run / "checkpoint.json", expected_theta_size=THETA.size)
    params = yaml.safe_load((run / "config.yaml").read_text()) or {}
    learner: Mapping[str, Any] = params_file_section(params, "asv_learner") or {}
    sim: Mapping[str, Any] = params_file_section(params, "asv_simulator") or {}
    scenario = sim.get("scenario_file") or None
    if scenario is not None and not Path(scenario).is_absolute():
        scenario = str((run / scenario).resolve())
    return np.asarray(ckpt.theta, dtype=float), int(learner.get("seed", 0)), scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", type=Path, help="a run folder (checkpoint + config.yaml)")
    ap.add_argument("--theta", type=float, nargs=THETA.size, help="a theta instead of a run")
    ap.add_argument("--seed", type=int, default=None, help="base seed (default: the run's)")
    ap.add_argument("--seeds", type=int, default=8, help="number of held-out seeds (8)")
    ap.add_argument("--scenario", default=None, help="scenario file (default: the run's)")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--no-progress", action="store_true", help=NO_PROGRESS_HELP)
    args = ap.parse_args(argv)
    if (args.run is None) == (args.theta is None):
        ap.error("give a run folder or --theta")
    try:
        if args.run is not None:
            theta, seed, scenario = _run_settings(args.run)
        else:
            theta, seed, scenario = np.asarray(args.theta, dtype=float), 0, None
    except Exception as exc:  # a CLI: one readable line
        print(f"asv_learner.evaluate: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    seed = seed if args.seed is None else args.seed
    setup = RolloutSetup(scenario_file=args.scenario or scenario)
    with (
        ParallelRunner(setup, args.workers) as runner,
        episode_progress(
            runner, 2 * args.seeds, "held-out theta_0 and learned", enabled=not args.no_progress
        ),
    ):
        cmp = heldout_comparison(runner, THETA_0, theta, seed, args.seeds)
    print(cmp.text())
    if args.json is not None:
        args.json.write_text(json.dumps(cmp.to_dict(), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
