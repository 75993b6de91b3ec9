"""Offline learner update from recorded episodes (SPEC section 6, "Record/replay").

Reads episode MCAP files written by the recorder node (``asv_bringup.bag_reader``), takes
their VesselState and PolicySensitivity messages and computes the update exactly as the
online learner does (same joins, screening and core update: ``learning_loop``), so the
episodes of one online update give the same theta_after.

    python -m asv_learner.offline [--config PARAMS.yaml] --theta-from-first-message FILES...
    python -m asv_learner.offline --theta 0.55 0.55 3 ... FILES...

``--config``: the learner's parameters (a flat YAML mapping of LearnerNodeConfig fields, or
the ROS params file of ``asv_learner``); default: the node's defaults.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from asv_learner.learner_node_config import LearnerNodeConfig, load_node_config
from asv_learner.learning_loop import LearningError, UpdateOutcome, update_from_messages
from asv_mpc_controller.theta import THETA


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


def offline_update(
    paths: Sequence[str | Path],
    config: LearnerNodeConfig | None = None,
    *,
    theta: Sequence[float] | None = None,
    update_index: int = 1,
) -> UpdateOutcome:
    """The update the recorded episodes give; ``theta`` None: their first message's theta."""
    cfg = config if config is not None else LearnerNodeConfig()
    states, sensitivities = read_messages(paths, cfg)
    if not states:
        raise LearningError(f"no {cfg.state_topic} messages in {[str(p) for p in paths]}")
    return update_from_messages(
        states,
        sensitivities,
        cfg.learner_config(),
        theta=None if theta is None else np.asarray(theta, dtype=float),
        update_index=update_index,
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m asv_learner.offline",
        description="LSTD-based DPG update (Algorithm 1) from recorded episode MCAP files.",
    )
    p.add_argument("files", nargs="+", type=Path, help="episode MCAP files (episode_NNNN.mcap)")
    p.add_argument("--config", type=Path, help="learner parameters YAML (default: defaults)")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--theta-from-first-message",
        action="store_true",
        help="theta_before = the theta of the first PolicySensitivity message",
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
    if outcome.skipped:
        print(f"asv_learner.offline: update skipped: {rec['skip_reason']}", file=sys.stderr)
        return 1
    print(f"episodes_used: {rec['episodes_used']}  transitions_used: {rec['transitions_used']}")
    print(f"J_mean: {rec['J_mean']!r}")
    print(f"gradient_norm: {rec['gradient_norm']!r}")
    print("theta_after: " + " ".join(repr(float(v)) for v in outcome.theta_after))
    return 0


if __name__ == "__main__":
    sys.exit(main())
