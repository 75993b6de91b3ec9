"""Offline learner update from recorded episodes (docs/recording.md, "Offline update").

Reads episode MCAP files written by the recorder node (``asv_recording.bag_reader``), joins their
VesselState and PolicySensitivity messages exactly as the online learner does (same collector,
same screening; per file and worker, so the episodes of a run with W > 1 workers join as the
online learner joined them, by (worker, episode, step)), and computes what the online update
computed from them: the configured estimator's gradient (``estimator``: parameter_space,
finite_difference or lstd_dpg) and the step the step rule proposes -- so the batch episodes
of one online update give its ``gradient_z`` and ``proposed_step_z``. (Whether the step was
then taken is the safety evaluation's verdict, which needs new episodes: see the online
record's ``safety``.)

    python -m asv_learner.offline [--config PARAMS.yaml] --theta-from-first-message FILES...
    python -m asv_learner.offline --theta 0.55 0.55 3 ... FILES...
    ros2 run asv_learner offline --theta-from-first-message FILES...   # a ROS 2 install

Progress: a bar over the files read on stderr (``--no-progress``: none).

``--config``: the learner's parameters (a flat YAML mapping of LearnerNodeConfig fields, or
the ROS params file of ``asv_learner``); default: the node's defaults. The episodes are taken
in the order of the files (the update's episode records, ``checkpoint.json``, give it: with
W > 1 workers the ids alone do not). For parameter_space and finite_difference the files are
the update's pairs in order (+, -, +, -, ...), and
``--theta-from-first-message`` takes theta_before as the midpoint of the first pair.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asv_learner.episode_collector import EpisodeCollector, outcome_from_episode
from asv_learner.estimators import FiniteDifferenceEstimator, ParameterSpaceEstimator
from asv_learner.learner_node_config import LearnerNodeConfig, load_node_config
from asv_learner.progress_bar import NO_PROGRESS_HELP, counting_bar
from asv_learner.rollout import EpisodeSpec
from asv_learner.screening import EpisodeExclusion, screen_episode
from asv_learner.transitions import Episode
from asv_model.vessel import load_vessel
from asv_mpc_controller.theta import (
    DEFAULT_COORDINATES,
    THETA,
    ThetaCoordinates,
    coordinates_for_vessel,
    validate_theta,
)


class LearningError(RuntimeError):
    """An offline update cannot be computed (no messages, no usable episode, too few pairs)."""


@dataclass(frozen=True, eq=False)
class RecordedEpisode:
    """One episode of the files: its worker (namespace of its recorded topics), the joined
    episode and the collector that joined it (its first theta, its safety figures)."""

    worker: str
    episode: Episode
    collector: EpisodeCollector


def read_episodes(
    paths: Iterable[str | Path],
    config: LearnerNodeConfig,
    on_file: Callable[[Path], None] | None = None,
) -> list[RecordedEpisode]:
    """The episodes of the files, in the order of the files (within a file by episode id),
    joined from their VesselState and PolicySensitivity messages with the online learner's
    collector: one collector per file and worker, so ids of different workers never mix.
    ``on_file(path)`` after each file (a progress bar)."""
    from asv_recording.bag_reader import episode_worker, messages_of, read_episode

    out: list[RecordedEpisode] = []
    for path in paths:
        topics = read_episode(path, matching=(config.state_topic, config.sensitivity_topic))
        collector = EpisodeCollector(
            bootstrap_truncated=config.learning.bootstrap_truncated, max_pending=10**6
        )
        for _, msg in messages_of(topics, config.state_topic):
            collector.on_state(msg)
        for _, msg in messages_of(topics, config.sensitivity_topic):
            collector.on_sensitivity(msg)
        worker = episode_worker(topics, config.state_topic)
        out += [RecordedEpisode(worker, e, collector) for e in collector.finalize_all()]
        if on_file is not None:
            on_file(Path(path))
    return out


@dataclass(frozen=True, eq=False)
class OfflineUpdate:
    """The recorded batch's gradient and the proposed step (see the module docstring)."""

    record: dict[str, Any]
    theta_before: np.ndarray
    theta_after: np.ndarray  # theta_before + the proposed step (before any safety check)


def offline_update(
    paths: Sequence[str | Path],
    config: LearnerNodeConfig | None = None,
    *,
    theta: Sequence[float] | None = None,
    update_index: int = 1,
    coordinates: ThetaCoordinates = DEFAULT_COORDINATES,
    on_file: Callable[[Path], None] | None = None,
) -> OfflineUpdate:
    """The update the recorded episodes give; ``theta`` None: taken from the messages;
    ``coordinates``: the run's vessel's (the controller's ``theta_scale``); ``on_file``: see
    ``read_episodes``."""
    cfg = config if config is not None else LearnerNodeConfig()
    recorded = read_episodes(paths, cfg, on_file)
    if not recorded:
        raise LearningError(f"no {cfg.state_topic} messages in {[str(p) for p in paths]}")
    outcomes, excluded = [], []
    counters: Counter[str] = Counter()
    for r in {id(r.collector): r for r in recorded}.values():
        counters.update(r.collector.counters)
    for r in recorded:
        e, name = r.episode, {"episode": r.episode.episode, "worker": r.worker}
        seen = r.collector.first_theta(e.episode)
        if seen is None:
            excluded.append(
                {
                    **name,
                    "exclusion": EpisodeExclusion.NO_SENSITIVITY,
                    "reason": "no PolicySensitivity message",
                }
            )
            continue
        screening = screen_episode(e, seen, seen)
        if screening:
            excluded.append({**name, "exclusion": screening.reason, "reason": str(screening)})
            continue
        spec = EpisodeSpec(tuple(float(v) for v in seen), -1, transitions=True)
        outcomes.append(outcome_from_episode(spec, e, r.collector.safety(e.episode)))
    if not outcomes:
        raise LearningError("no usable episode in the files")
    estimator = cfg.make_estimator()
    paired = isinstance(estimator, ParameterSpaceEstimator | FiniteDifferenceEstimator)
    if paired and len(outcomes) % 2:
        raise LearningError(f"{estimator.name} needs pairs: {len(outcomes)} usable episodes")
    if isinstance(estimator, ParameterSpaceEstimator):
        estimator = ParameterSpaceEstimator(pairs=len(outcomes) // 2, sigma=estimator.sigma)
    if theta is not None:
        before = validate_theta(theta)
    elif paired:
        first = np.asarray(outcomes[0].spec.theta) + np.asarray(outcomes[1].spec.theta)
        before = validate_theta(first / 2)
    else:
        before = validate_theta(outcomes[0].spec.theta)
    specs = [o.spec for o in outcomes]
    est = estimator.estimate(before, specs, outcomes, coordinates)
    dz, clipped = cfg.experiment_config().step.step(est.gradient, coordinates, natural=est.natural)
    after = coordinates.moved(before, dz)
    gradient = est.gradient_theta
    record = {
        "update_index": int(update_index),
        "estimator": estimator.name,
        "theta_before": before.tolist(),
        "theta_after": after.tolist(),
        "gradient_z": est.gradient.tolist(),
        "gradient": gradient.tolist(),
        "gradient_norm": float(np.linalg.norm(gradient)),
        "proposed_step_z": dz.tolist(),
        "trust_region_active": clipped,
        "J": [o.cost for o in outcomes],
        "J_mean": est.batch_cost,
        "episodes_used": len(outcomes),
        "episodes_excluded": excluded,
        "transitions_used": sum(len(o.episode.transitions) for o in outcomes if o.episode),
        "messages": dict(counters),
    }
    return OfflineUpdate(record, before, after)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m asv_learner.offline",
        description="The learner's gradient and proposed step from recorded episode MCAP files.",
    )
    p.add_argument("files", nargs="+", type=Path, help="episode MCAP files (episode_NNNN.mcap)")
    p.add_argument("--config", type=Path, help="learner parameters YAML (default: defaults)")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--theta-from-first-message",
        action="store_true",
        help="theta_before from the messages (lstd_dpg: the first policy output's; "
        "parameter_space: the midpoint of the first pair)",
    )
    source.add_argument(
        "--theta", type=float, nargs=THETA.size, metavar="V", help="theta_before (14 values)"
    )
    p.add_argument("--update-index", type=int, default=1, help="index of the update (record)")
    p.add_argument(
        "--vessel",
        type=Path,
        help="vessel YAML of the recorded run (theta's normalised coordinates; default: the "
        "shipped default vessel)",
    )
    p.add_argument("--json", type=Path, help="also write the full update record to this file")
    p.add_argument("--no-progress", action="store_true", help=NO_PROGRESS_HELP)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        config = load_node_config(args.config)
        coordinates = coordinates_for_vessel(load_vessel(args.vessel))  # None: the shipped one
        with counting_bar(
            len(args.files), "reading episodes", "file", enabled=not args.no_progress
        ) as bar:
            outcome = offline_update(
                args.files,
                config,
                theta=args.theta,
                update_index=args.update_index,
                coordinates=coordinates,
                on_file=lambda _: bar.update(1),
            )
    except Exception as exc:  # a CLI: one readable line, non-zero exit
        print(f"asv_learner.offline: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    rec = outcome.record
    if args.json is not None:
        args.json.write_text(json.dumps(rec, indent=1, default=str) + "\n", encoding="utf-8")
    for e in rec["episodes_excluded"]:
        print(f"excluded episode {e['episode']}: {e['reason']}", file=sys.stderr)
    print(f"estimator: {rec['estimator']}  episodes_used: {rec['episodes_used']}")
    print(f"J_mean: {rec['J_mean']!r}")
    print(f"gradient_norm: {rec['gradient_norm']!r}")
    print("theta_after: " + " ".join(repr(float(v)) for v in outcome.theta_after))
    return 0


if __name__ == "__main__":
    sys.exit(main())
