"""Replicated learning runs (issue 23): R runs with independent base seeds, each judged on its
own held-out seeds, resumable, summarised as mean, SD and a 95 % t interval.

Replicate r runs with base seed ``first_seed + r`` (replicate 0 is the single run of the same
configuration: the learner node's default seed is 0) the method of the study:

- ``learner``: :func:`asv_learner.experiment.run_experiment`, the driver the learner node runs
  (its estimator and experiment config from a :class:`LearnerNodeConfig`, e.g. a preset's
  ``asv_learner`` section), on the ROS-free closed loop;
- a baseline of :mod:`asv_learner.baselines` at the same episode budget with the same
  evaluation seeds and held-out protocol.

Each replicate's held-out seeds come from the "heldout" stream of its base seed, with any seed
that the replicate's training or evaluation ran left out; the summary checks that they are
disjoint from every other replicate's training and evaluation seeds as well (``overlaps``).
The ratio J(theta_final) / J(theta_0) is over the same held-out seeds, exploration off.

Resuming: each finished replicate is written atomically to ``DIR/replicate_NNN.json`` (with
the study's definition); a restart with the same definition skips those and says so; a
replicate killed mid-run has no file and runs again (bit-identically: everything is seeded).
A file of another definition is refused. ``DIR/study.json`` holds the whole study.

    ./asv run asv_learner.study --learner-config FILE --replicates 5 --out DIR
    ./asv run asv_bringup.study --preset parameter_space --replicates 5 --out DIR   # presets
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asv_common.config_io import to_mapping
from asv_learner.config import REMOVED_FIELDS
from asv_learner.experiment import (
    EpisodeRunner,
    Evaluation,
    ExperimentConfig,
    evaluate,
    evaluation_seeds,
    is_evaluation_tag,
)
from asv_learner.learner_node_config import LearnerNodeConfig, load_node_config
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec, ParallelRunner, RolloutSetup
from asv_learner.seeds import episode_seed
from asv_learner.study_stats import Summary, summarize
from asv_mpc_controller.theta import THETA, THETA_0, ThetaCoordinates, validate_theta

FloatArray = NDArray[np.float64]
METHODS = ("learner", "theta_g_line", "random_search", "cma_es")
SCHEMA = "asv_learner.study/1"
HELDOUT_TAG = "held-out"
#: the LearnerNodeConfig fields a ROS-free run reads (make_estimator, experiment_config)
LEARNING_FIELDS = (
    "estimator",
    "perturbation_pairs",
    "perturbation_sigma",
    "difference_pairs",
    "difference_step",
    "episodes_per_update",
    "updates",
    "learning_rate",
    "trust_region",
    "momentum",
    "safe_updates",
    "backtracks",
    "evaluation_episodes",
    "learning",
    "seed",
)


@dataclass(frozen=True)
class StudyConfig:
    """What a study runs; everything that decides its results (timing and load aside)."""

    method: str = "learner"
    replicates: int = 5
    first_seed: int = 0  # replicate r: base seed first_seed + r
    heldout_episodes: int = 8
    # baselines: episodes per run (0: the learner's nominal budget of ``learner``'s config)
    budget: int = 0
    confidence: float = 0.95
    learner: LearnerNodeConfig = field(default_factory=LearnerNodeConfig)
    # the learner: refuse a safe candidate whose J rises by more than worse_z paired SEs
    # (ExperimentConfig.refuse_worse); None: the learner config's behaviour (off)
    worse_z: float | None = None
    theta_0: tuple[float, ...] = tuple(float(v) for v in THETA_0)
    # baselines' settings (asv_learner.baselines)
    line_range: tuple[float, float] = (0.0, 1.5)  # theta_g values the line search spans
    random_sigma: float = 0.2  # random search: E||dz|| of a proposal (normalised units)
    cma_sigma: float = 0.2  # CMA-ES: initial step size sigma_0 (normalised units)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method: must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.replicates < 1:
            raise ValueError("replicates: must be >= 1")
        if not 0 <= self.first_seed < 2**31 - self.replicates:
            raise ValueError("first_seed: must be in [0, 2^31 - replicates)")
        if self.heldout_episodes < 1:
            raise ValueError("heldout_episodes: must be >= 1")
        if self.budget < 0:
            raise ValueError("budget: must be >= 0 (0: the learner's)")
        if not 0.0 < self.confidence < 1.0:
            raise ValueError("confidence: must be in (0, 1)")
        if self.learner.evaluation_episodes < 1:
            raise ValueError("learner.evaluation_episodes: the study needs >= 1 (the protocol)")
        if self.worse_z is not None and not self.worse_z >= 0.0:
            raise ValueError("worse_z: must be >= 0")
        lo, hi = self.line_range
        if not lo < hi:
            raise ValueError("line_range: needs low < high")
        if not (self.random_sigma > 0 and self.cma_sigma > 0):
            raise ValueError("random_sigma, cma_sigma: must be > 0")
        validate_theta(self.theta_0)
        if self.method != "learner" and self.episode_budget() < 2 * self.evaluation_episodes:
            raise ValueError("budget: a baseline needs room for theta_0 and one candidate")

    @property
    def evaluation_episodes(self) -> int:
        return self.learner.evaluation_episodes

    def base_seeds(self) -> tuple[int, ...]:
        return tuple(self.first_seed + r for r in range(self.replicates))

    def nominal_learner_budget(self) -> int:
        """The learner's episodes without shortened steps: theta_0's evaluation, then per
        update its batch and one candidate evaluation."""
        e = self.evaluation_episodes
        return e + self.learner.updates * (self.learner.batch_episodes() + e)

    def episode_budget(self) -> int:
        """Episodes per run of a baseline (the learner's own count varies with shortening)."""
        return self.budget or self.nominal_learner_budget()

    def experiment_config(self, base_seed: int, coordinates: ThetaCoordinates) -> ExperimentConfig:
        cfg = dataclasses.replace(
            self.learner.experiment_config(), base_seed=base_seed, coordinates=coordinates
        )
        if self.worse_z is not None:
            cfg = dataclasses.replace(cfg, refuse_worse=True, worse_z=self.worse_z)
        return cfg

    def definition(self, setup: RolloutSetup | None) -> dict[str, Any]:
        """The study's identity in its files (a resumed study must match it)."""
        config = to_mapping(self)
        # the learner node's ROS plumbing (workers, topics, timeouts) decides nothing here
        learner = config["learner"]
        config["learner"] = {k: v for k, v in learner.items() if k in LEARNING_FIELDS}
        if learner.get("refuse_worse"):  # the node's filter, when on (off: the identity before it)
            config["learner"].update(refuse_worse=True, worse_z=learner["worse_z"])
        if learner.get("step_rule") == "paper":  # the paper's step (the default: as before it)
            config["learner"].update(step_rule="paper")
        return {
            "config": config,
            "setup": None if setup is None else to_mapping(setup),
        }


def _as_written_now(definition: Any) -> Any:
    """A saved definition without the LearnerConfig fields removed since it was written
    (``config.REMOVED_FIELDS``, the former test-only step): they decided nothing, so a study
    written with them still resumes."""
    config = definition.get("config") if isinstance(definition, dict) else None
    learner = config.get("learner") if isinstance(config, dict) else None
    learning = learner.get("learning") if isinstance(learner, dict) else None
    if isinstance(learning, dict):
        for name in REMOVED_FIELDS:
            learning.pop(name, None)
    return definition


class BudgetExceeded(RuntimeError):
    """A method asked for more episodes than its budget."""


class RecordingRunner:
    """Runs specs on ``runner`` and keeps every outcome (what the replicate deployed);
    ``budget``: refuse a batch that would run more episodes; ``on_episodes(n)`` after each."""

    def __init__(
        self,
        runner: EpisodeRunner,
        budget: int | None = None,
        on_episodes: Callable[[int], None] | None = None,
    ) -> None:
        self.runner, self.budget, self.on_episodes = runner, budget, on_episodes
        self.outcomes: list[EpisodeOutcome] = []

    @property
    def used(self) -> int:
        return len(self.outcomes)

    @property
    def remaining(self) -> int:
        return (self.budget - self.used) if self.budget is not None else sys.maxsize

    def run_many(self, specs: Sequence[EpisodeSpec]) -> list[EpisodeOutcome]:
        if self.budget is not None and self.used + len(specs) > self.budget:
            raise BudgetExceeded(
                f"{self.used} + {len(specs)} episodes exceed the budget of {self.budget}"
            )
        out = self.runner.run_many(specs)
        self.outcomes += out
        if self.on_episodes is not None:
            self.on_episodes(len(out))
        return out


@dataclass(frozen=True)
class MethodContext:
    """What a method is given for one replicate."""

    study: StudyConfig
    base_seed: int
    coordinates: ThetaCoordinates
    evaluation_seeds: tuple[int, ...]


@dataclass
class MethodResult:
    theta: FloatArray
    details: dict[str, Any] = field(default_factory=dict)


Method = Callable[[RecordingRunner, FloatArray, MethodContext], MethodResult]


def learner_method(
    runner: RecordingRunner, theta_0: FloatArray, ctx: MethodContext
) -> MethodResult:
    """The learner node's run, ROS-free: run_experiment with the config's estimator."""
    from asv_learner.experiment import run_experiment

    config = ctx.study.experiment_config(ctx.base_seed, ctx.coordinates)
    result = run_experiment(runner, ctx.study.learner.make_estimator(), theta_0, config)
    return MethodResult(
        result.theta,
        {
            "curve": result.curve(),
            "refusals": result.refusals,
            "refusals_per_update": [u.refusals for u in result.updates],
            "updates": [
                {
                    "update": u.update_index,
                    "step_scale": u.step_scale,
                    "safety": u.safety,
                    "refused_unsafe": u.refused_unsafe,
                    "refused_worse": u.refused_worse,
                    "J_batch": u.batch_cost,
                    "J_evaluation": None if u.evaluation is None else u.evaluation.mean_cost,
                }
                for u in result.updates
            ],
        },
    )


def method_for(name: str) -> Method:
    if name == "learner":
        return learner_method
    from asv_learner import baselines

    return baselines.METHODS[name]


def heldout_for(base_seed: int, count: int, exclude: set[int]) -> tuple[int, ...]:
    """``count`` seeds of the held-out stream of ``base_seed``, any in ``exclude`` skipped."""
    out: list[int] = []
    i = 0
    while len(out) < count:
        s = episode_seed(base_seed, 0, i, "heldout")
        if s not in exclude and s not in out:
            out.append(s)
        i += 1
    return tuple(out)


def _unsafe(outcomes: Sequence[EpisodeOutcome]) -> dict[str, int]:
    return {
        "episodes": sum(not o.safe for o in outcomes),
        "collided": sum(o.collided for o in outcomes),
        "outside_S": sum(o.docking_steps_outside_s > 0 for o in outcomes),
        "not_docked": sum(not o.docked for o in outcomes),
    }


def _evaluation_dict(ev: Evaluation) -> dict[str, Any]:
    return {
        "J": ev.costs,
        "J_mean": ev.mean_cost,
        "docked": sum(o.docked for o in ev.outcomes),
        "unsafe": _unsafe(ev.outcomes),
        "min_clearance": ev.min_clearance,
    }


def run_replicate(
    study: StudyConfig,
    index: int,
    runner: EpisodeRunner,
    coordinates: ThetaCoordinates,
    on_episodes: Callable[[int], None] | None = None,
    method: Method | None = None,
) -> dict[str, Any]:
    """One replicate: the method's run, then theta_0 and the final theta on held-out seeds."""
    base = study.base_seeds()[index]
    theta_0 = validate_theta(study.theta_0)
    eval_seeds = evaluation_seeds(base, study.evaluation_episodes)
    budget = None if study.method == "learner" else study.episode_budget()
    recorder = RecordingRunner(runner, budget, on_episodes)
    load_start = os.getloadavg()[0]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    ctx = MethodContext(study, base, coordinates, eval_seeds)
    res = (method or method_for(study.method))(recorder, theta_0, ctx)
    deployed = list(recorder.outcomes)
    used_seeds = {o.spec.seed for o in deployed}
    training = sorted({o.spec.seed for o in deployed if not is_evaluation_tag(o.spec.tag)})
    held = heldout_for(base, study.heldout_episodes, used_seeds)
    judge = RecordingRunner(runner, None, on_episodes)
    before = evaluate(judge, theta_0, held, f"{HELDOUT_TAG} theta_0")
    after = evaluate(judge, res.theta, held, f"{HELDOUT_TAG} final")
    cpu = time.process_time() - cpu0 + sum(o.cpu_time for o in deployed + judge.outcomes)
    return {
        "replicate": index,
        "base_seed": base,
        "method": study.method,
        "ratio": after.mean_cost / before.mean_cost,
        "theta_final": [float(v) for v in res.theta],
        "theta_final_named": dict(zip(THETA.labels(), map(float, res.theta), strict=True)),
        "episodes_used": len(deployed),
        "budget": budget,
        "unsafe_deployed": _unsafe(deployed),
        "evaluation_seeds": list(eval_seeds),
        "training_seeds": training,
        "heldout_seeds": list(held),
        "heldout": {"theta_0": _evaluation_dict(before), "final": _evaluation_dict(after)},
        "details": res.details,
        "timing": {
            "wall_s": time.perf_counter() - wall0,
            "cpu_s": cpu,
            "load_start": load_start,
            "load_end": os.getloadavg()[0],
        },
    }


def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` so that a kill leaves the old file or the new one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def replicate_path(out: Path, index: int) -> Path:
    return out / f"replicate_{index:03d}.json"


def _overlaps(replicates: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Held-out seeds of one replicate that another replicate trained or evaluated on."""
    out = []
    for a in replicates:
        held = set(a["heldout_seeds"])
        for b in replicates:
            if b is a:
                continue
            common = held & (set(b["training_seeds"]) | set(b["evaluation_seeds"]))
            if common:
                out.append(
                    {
                        "heldout_of": a["replicate"],
                        "used_by": b["replicate"],
                        "seeds": sorted(common),
                    }
                )
    return out


def summarize_study(study: StudyConfig, replicates: Sequence[dict[str, Any]]) -> dict[str, Any]:
    ratio = summarize([r["ratio"] for r in replicates], study.confidence)
    return {
        "ratio": ratio.to_dict(),
        "ratio_text": ratio.text(),
        "unsafe_deployed": sum(r["unsafe_deployed"]["episodes"] for r in replicates),
        "unsafe_heldout_final": sum(
            r["heldout"]["final"]["unsafe"]["episodes"] for r in replicates
        ),
        "episodes_used": [r["episodes_used"] for r in replicates],
        "refusals": [r["details"].get("refusals") for r in replicates],
        "overlaps": _overlaps(replicates),
    }


def _git_commit() -> dict[str, Any]:
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(dirty)}


def replicate_line(r: dict[str, Any]) -> str:
    u = r["unsafe_deployed"]
    refusals = r["details"].get("refusals")
    return (
        f"replicate {r['replicate']} (base seed {r['base_seed']}): held-out ratio "
        f"{r['ratio']:.3f} (J {r['heldout']['theta_0']['J_mean']:.1f} -> "
        f"{r['heldout']['final']['J_mean']:.1f}), unsafe deployed {u['episodes']} "
        f"(collided {u['collided']}, outside S {u['outside_S']}, not docked "
        f"{u['not_docked']}), episodes {r['episodes_used']}"
        + ("" if refusals is None else f", refusals {refusals}")
        + f", theta_g {r['theta_final_named']['theta_g']:.3f}, "
        f"{r['timing']['wall_s']:.0f} s"
    )


def run_study(
    study: StudyConfig,
    out: Path,
    runner: EpisodeRunner,
    coordinates: ThetaCoordinates,
    *,
    setup: RolloutSetup | None = None,
    progress: bool = True,
    after_replicate: Callable[[int], None] | None = None,
    method: Method | None = None,
    log: Callable[[str], None] = print,
    argv: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the study into ``out``; returns (and writes) ``out/study.json``.

    ``after_replicate(index)`` is called once a replicate's file is written (tests stop a
    study there); ``method`` replaces the study's method (tests inject one)."""
    out.mkdir(parents=True, exist_ok=True)
    definition = study.definition(setup)
    load_start = os.getloadavg()
    wall0 = time.perf_counter()
    done: dict[int, dict[str, Any]] = {}
    for i in range(study.replicates):
        path = replicate_path(out, i)
        if not path.is_file():
            continue
        saved = json.loads(path.read_text(encoding="utf-8"))
        if _as_written_now(saved.get("definition")) != json.loads(json.dumps(definition)):
            raise ValueError(
                f"{path} belongs to another study (its definition differs): use another --out"
            )
        done[i] = saved["replicate"]
    if done:
        log(f"resuming: replicate(s) {sorted(done)} finished earlier, skipped")
    per_run = study.episode_budget() + 2 * study.heldout_episodes
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=study.replicates * per_run,
            initial=len(done) * per_run,
            unit="episode",
            file=sys.stderr,
            desc=f"{study.method} x{study.replicates}",
        )
    resumed = sorted(done)
    try:
        for i in range(study.replicates):
            if i in done:
                continue
            rec = run_replicate(
                study,
                i,
                runner,
                coordinates,
                None if bar is None else bar.update,
                method,
            )
            write_json_atomic(replicate_path(out, i), {"definition": definition, "replicate": rec})
            done[i] = rec
            line = replicate_line(rec)
            if bar is not None:
                bar.write(line, file=sys.stderr)
            log(line)
            if after_replicate is not None:
                after_replicate(i)
    finally:
        if bar is not None:
            bar.close()
    replicates = [done[i] for i in range(study.replicates)]
    summary = summarize_study(study, replicates)
    result = {
        "schema": SCHEMA,
        "definition": definition,
        "replicates": replicates,
        "summary": summary,
        "run": {
            "argv": list(sys.argv if argv is None else argv),
            "git": _git_commit(),
            "load_start": list(load_start),
            "load_end": list(os.getloadavg()),
            "wall_s": time.perf_counter() - wall0,
            "resumed_replicates": resumed,
            "cpu_count": os.cpu_count(),
        },
    }
    write_json_atomic(out / "study.json", result)
    log(f"{study.method}: held-out ratio {summary['ratio_text']}")
    log(
        f"unsafe episodes deployed {summary['unsafe_deployed']} in all; episodes per replicate "
        f"{summary['episodes_used']}; held-out seeds overlapping another replicate's "
        f"training/evaluation: {len(summary['overlaps'])}"
    )
    return result


def ratio_summary(result: dict[str, Any]) -> Summary:
    """The held-out ratio's summary of a study result (``study.json``), recomputed."""
    conf = result["definition"]["config"]["confidence"]
    return summarize([r["ratio"] for r in result["replicates"]], conf)


# --- command line ---------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="asv_learner.study", description=__doc__.splitlines()[0] if __doc__ else None
    )
    ap.add_argument("--out", required=True, help="folder of the study (resumed if it exists)")
    ap.add_argument("--method", choices=METHODS, default="learner")
    ap.add_argument("--replicates", type=int, default=StudyConfig.replicates)
    ap.add_argument("--first-seed", type=int, default=None, help="default: the config's seed")
    ap.add_argument("--heldout", type=int, default=StudyConfig.heldout_episodes)
    ap.add_argument("--budget", type=int, default=0, help="baselines' episodes (0: learner's)")
    ap.add_argument(
        "--learner-config",
        default=None,
        help="learner settings: a ROS params file with an asv_learner section (e.g. a preset) "
        "or a flat mapping; default: the learner node's defaults",
    )
    ap.add_argument("--updates", type=int, default=None, help="override the config's updates")
    ap.add_argument(
        "--refuse-worse",
        type=float,
        default=None,
        metavar="Z",
        help="learner: also refuse a candidate whose J rises by > Z paired SEs",
    )
    ap.add_argument("--trust-region", type=float, default=None, help="override trust_region")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--vessel", default=None)
    ap.add_argument("--mpc", default=None)
    ap.add_argument("--workers", type=int, default=None, help="default: the core count")
    ap.add_argument("--no-progress", action="store_true")
    return ap


def main(
    argv: Sequence[str] | None = None,
    *,
    learner: LearnerNodeConfig | None = None,
    setup: RolloutSetup | None = None,
    theta_0: Sequence[float] | None = None,
    command: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The command line; ``learner``/``setup``/``theta_0`` are what a preset resolved to
    (asv_bringup.study), the command line's files win over them; ``command``: the command
    line recorded in the JSON (default: this process's)."""
    args = build_parser().parse_args(argv)
    cfg = learner if learner is not None else load_node_config(args.learner_config)
    if args.updates is not None:
        cfg = dataclasses.replace(cfg, updates=args.updates)
    if args.trust_region is not None:
        cfg = dataclasses.replace(cfg, trust_region=args.trust_region)
    base = setup or RolloutSetup()
    setup = dataclasses.replace(
        base,
        scenario_file=args.scenario or base.scenario_file,
        vessel_file=args.vessel or base.vessel_file,
        mpc_file=args.mpc or base.mpc_file,
    )
    study = StudyConfig(
        method=args.method,
        replicates=args.replicates,
        first_seed=cfg.seed if args.first_seed is None else args.first_seed,
        heldout_episodes=args.heldout,
        budget=args.budget,
        learner=cfg,
        worse_z=args.refuse_worse,
        theta_0=tuple(float(v) for v in (THETA_0 if theta_0 is None else theta_0)),
    )
    print(
        f"study: {study.method} x{study.replicates}, base seeds {list(study.base_seeds())}, "
        f"setup {setup}",
        flush=True,
    )
    with ParallelRunner(setup, args.workers) as runner:
        return run_study(
            study,
            Path(args.out),
            runner,
            setup.coordinates(),
            setup=setup,
            progress=not args.no_progress,
            argv=command if command is not None else sys.argv,
        )


if __name__ == "__main__":
    main()
