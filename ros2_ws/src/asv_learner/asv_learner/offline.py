"""Offline learner update from recorded episodes (SPEC section 6, "Record/replay").

Reads episode MCAP files written by the recorder node (``asv_bringup.bag_reader``), joins their
VesselState and PolicySensitivity messages exactly as the online learner does (same collector,
same screening), and computes what the online update computed from them: the configured
estimator's gradient (``estimator``: parameter_space or lstd_dpg) and the step the step rule
proposes -- so the batch episodes of one online update give its ``gradient_z`` and
``proposed_step_z``. (Whether the step was then taken is the safety evaluation's verdict,
which needs new episodes: see the online record's ``safety``.)

    python -m asv_learner.offline [--config PARAMS.yaml] --theta-from-first-message FILES...
    python -m asv_learner.offline --theta 0.55 0.55 3 ... FILES...

``--config``: the learner's parameters (a flat YAML mapping of LearnerNodeConfig fields, or
the ROS params file of ``asv_learner``); default: the node's defaults. For parameter_space the
files are the update's pairs in episode order (+, -, +, -, ...), and
``--theta-from-first-message`` takes theta_before as the midpoint of the first pair.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asv_learner.estimators import ParameterSpaceEstimator
from asv_learner.experiment import apply_step
from asv_learner.learner_node_config import LearnerNodeConfig, load_node_config
from asv_learner.learning_loop import (
    EpisodeCollector,
    LearningError,
    outcome_from_episode,
    screen_episode,
)
from asv_learner.rollout import EpisodeSpec
from asv_mpc_controller.theta import THETA, THETA_SCALE, validate_theta


def _topic(name: str) -> str:
    return name.strip().lstrip("/")


def read_messages(
    paths: Iterable[str | Path], config: LearnerNodeConfig
) -> tuple[list[Any], list[Any]]:
    """(VesselState messages, PolicySensitivity messages) of the files, in recording order."""
    from asv_bringup.bag_reader import read_episode  # rclpy and mcap only when reading files

    states: list[Any] = []
    sensitivities: list[Any] = []
    wanted = {_topic(config.state_topic): states, _topic(config.sensitivity_topic): sensitivities}
    for path in paths:
        for topic, messages in read_episode(path).items():
            target = wanted.get(_topic(topic))
            if target is not None:
                target.extend(msg for _, msg in messages)
    return states, sensitivities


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
) -> OfflineUpdate:
    """The update the recorded episodes give; ``theta`` None: taken from the messages."""
    cfg = config if config is not None else LearnerNodeConfig()
    states, sensitivities = read_messages(paths, cfg)
    if not states:
        raise LearningError(f"no {cfg.state_topic} messages in {[str(p) for p in paths]}")
    collector = EpisodeCollector(bootstrap_truncated=cfg.bootstrap_truncated, max_pending=10**6)
    for msg in states:
        collector.on_state(msg)
    for msg in sensitivities:
        collector.on_sensitivity(msg)
    episodes = collector.finalize_all()
    outcomes, excluded = [], []
    for e in episodes:
        seen = collector.first_theta(e.episode)
        if seen is None:
            excluded.append({"episode": e.episode, "reason": "no PolicySensitivity message"})
            continue
        reason = screen_episode(e, seen, seen)
        if reason:
            excluded.append({"episode": e.episode, "reason": reason})
            continue
        spec = EpisodeSpec(tuple(float(v) for v in seen), -1, transitions=True)
        outcomes.append(outcome_from_episode(spec, e, collector.safety(e.episode)))
    if not outcomes:
        raise LearningError("no usable episode in the files")
    estimator = cfg.make_estimator()
    if isinstance(estimator, ParameterSpaceEstimator):
        if len(outcomes) % 2:
            raise LearningError(f"parameter_space needs pairs: {len(outcomes)} usable episodes")
        estimator = ParameterSpaceEstimator(pairs=len(outcomes) // 2, sigma=estimator.sigma)
    if theta is not None:
        before = validate_theta(theta)
    elif isinstance(estimator, ParameterSpaceEstimator):
        first = np.asarray(outcomes[0].spec.theta) + np.asarray(outcomes[1].spec.theta)
        before = validate_theta(first / 2)
    else:
        before = validate_theta(outcomes[0].spec.theta)
    specs = [o.spec for o in outcomes]
    est = estimator.estimate(before, specs, outcomes)
    dz, clipped = cfg.experiment_config().step.step(est.gradient)
    after = apply_step(before, dz)
    gradient = est.gradient / THETA_SCALE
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
        "messages": collector.counters,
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
    p.add_argument("--json", type=Path, help="also write the full update record to this file")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        config = load_node_config(args.config)
        outcome = offline_update(
            args.files, config, theta=args.theta, update_index=args.update_index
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
