"""The report's learning history: the LearningUpdate messages of ``learning.mcap``, their
entries cross-checked against the recorded episodes and the learner's checkpoint, the
learning curve and the final episode. Part of ``asv_bringup.report``."""

from __future__ import annotations

import json
import math
from collections import Counter
from typing import Any

import numpy as np

from asv_bringup.report_episodes import UPDATE
from asv_bringup.run_folder import RunFolder

J_TOLERANCE = 1e-6  # relative, recorded J vs the learner's episode_costs


def read_updates(folder: RunFolder) -> tuple[list[tuple[int, Any]], dict[str, int], list[str]]:
    """LearningUpdate messages with their receive times, message counts, problems."""
    from asv_recording.bag_reader import BagReadError, messages_of, read_episode

    updates: list[tuple[int, Any]] = []
    counts: Counter[str] = Counter()
    problems = []
    for path in folder.learning_files():
        try:
            topics = read_episode(path)
        except BagReadError as exc:
            problems.append(str(exc))
            topics = read_episode(path, allow_truncated=True)
        for topic, msgs in topics.items():
            counts[topic] += len(msgs)
        updates += messages_of(topics, UPDATE)
    updates.sort(key=lambda tm: (tm[1].update_index, tm[0]))
    return updates, dict(counts), problems


def _norm(values: list[float]) -> float:
    return float(np.linalg.norm(values)) if values else 0.0


def read_checkpoint(folder: RunFolder) -> dict[str, Any] | None:
    try:
        doc = json.loads(folder.checkpoint.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _num(value: Any) -> float:
    """A history number (the checkpoint stores non-finite floats as strings)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def update_entry(
    index: int, msg: Any, record: dict[str, Any] | None, episodes: list[dict[str, Any]]
) -> dict[str, Any]:
    """One update from its LearningUpdate message (``msg``) and/or the checkpoint's history
    record; ``episodes``: the metrics of the batch's episodes that the learner used."""
    rec = record or {}
    if msg is not None:
        before, after = list(msg.theta_before), list(msg.theta_after)
        costs = [float(c) for c in msg.episode_costs]
        values = {
            "j_estimate": float(msg.j_estimate),
            "gradient": [float(v) for v in msg.gradient],
            "gradient_norm": float(msg.gradient_norm),
            "learning_rate": float(msg.learning_rate),
            "transitions_used": int(msg.transitions_used),
            "transitions_excluded": int(msg.transitions_excluded),
            "critic_v_condition": float(msg.critic_v_condition),
            "critic_w_condition": float(msg.critic_w_condition),
            "estimator": str(msg.estimator),
            "gradient_normalized_norm": _norm([float(v) for v in msg.gradient_normalized]),
            "step_scale": float(msg.step_scale),
            "safety": str(msg.safety),
            "evaluation_j": float(msg.evaluation_j),
            "evaluation_costs": [float(c) for c in msg.evaluation_costs],
            "evaluation_min_clearance": float(msg.evaluation_min_clearance),
            "evaluation_docking_steps_outside_S": int(msg.evaluation_docking_steps_outside_s),
        }
    else:
        ev = rec.get("evaluation") or {}
        before, after = list(rec.get("theta_before") or []), list(rec.get("theta_after") or [])
        costs = [_num(c) for c in rec.get("J") or []]
        values = {
            "j_estimate": _num(rec.get("J_mean")),
            "gradient": [_num(v) for v in rec.get("gradient") or []],
            "gradient_norm": _num(rec.get("gradient_norm")),
            "learning_rate": _num(rec.get("learning_rate")),
            "transitions_used": int(rec.get("transitions_used") or 0),
            "transitions_excluded": int(rec.get("transitions_excluded") or 0),
            "critic_v_condition": _num(rec.get("critic_condition")),
            "critic_w_condition": _num(rec.get("advantage_condition")),
            "estimator": str(rec.get("estimator") or ""),
            "gradient_normalized_norm": _num(rec.get("gradient_z_norm")),
            "step_scale": _num(rec.get("step_scale")),
            "safety": str(rec.get("safety") or ""),
            "evaluation_j": _num(ev.get("J_mean")),
            "evaluation_costs": [_num(c) for c in ev.get("J") or []],
            "evaluation_min_clearance": _num(ev.get("min_clearance")),
            "evaluation_docking_steps_outside_S": int(ev.get("docking_steps_outside_S") or 0),
        }
    recorded = [e["J"] for e in episodes]
    deviation = (
        max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(recorded, costs, strict=True))
        if len(recorded) == len(costs) and costs
        else None
    )
    return {
        "update": index,
        "skipped": bool(rec.get("skipped", False)),
        "skip_reason": rec.get("skip_reason") or "",
        "published": msg is not None,
        "episode_ids": [e["episode"] for e in episodes],
        "episode_workers": [e.get("worker", "/") for e in episodes],
        "episode_files": [e["file"] for e in episodes],
        "episodes_excluded": rec.get("episodes_excluded") or [],
        "transitions_excluded_by_reason": rec.get("transitions_excluded_by_reason") or {},
        "episode_costs": costs,
        "episode_costs_recorded": recorded,
        "J_consistent": deviation is not None and deviation <= J_TOLERANCE,
        **values,
        "theta_before": before,
        "theta_after": after,
        "theta_change_norm": _norm(list(np.subtract(after, before))) if before else None,
        "episode_lengths": [e["steps"] for e in episodes],
        "success": [e["success"] for e in episodes],
        "collisions": sum(e["collision"] for e in episodes),
        "docking_steps_outside_S": sum(e["docking_steps_outside_S"] for e in episodes),
        "solver_failures": sum(e["solver_failures"] for e in episodes),
    }


def learning_updates(
    update_msgs: list[tuple[int, Any]], checkpoint: dict[str, Any] | None, metrics: list[dict]
) -> list[dict[str, Any]]:
    """Per update: the message, the checkpoint record, the batch's recorded episodes (the
    record's used episode ids; without a record: the episodes of policy ``update - 1``)."""
    messages = {int(m.update_index): m for _, m in update_msgs}
    history = {
        int(r["update_index"]): r
        for r in (checkpoint or {}).get("history") or []
        if isinstance(r, dict) and isinstance(r.get("update_index"), int)
    }
    out = []
    for index in sorted(set(messages) | set(history)):
        record = history.get(index)
        if record is not None and isinstance(record.get("episodes"), list):
            used = [e for e in record["episodes"] if e.get("used", True)]
            found = (
                _recording_of(metrics, e.get("episode"), index - 1, e.get("worker")) for e in used
            )
            batch = [m for m in found if m is not None]
        else:
            batch = [m for m in metrics if m["policy_index"] == index - 1 and m["exploration"]]
        entry = update_entry(index, messages.get(index), record, batch)
        found = (_recording_of(metrics, i, index - 1) for i in accepted_evaluation_ids(record))
        entry["evaluation_files"] = [m["file"] for m in found if m is not None]
        out.append(entry)
    return out


def accepted_evaluation_ids(record: dict[str, Any] | None) -> list[Any]:
    """Episode ids of the evaluation of theta_after (the candidate the update took); none
    when the step was rejected (theta_after is theta_before, evaluated by an earlier update)."""
    rec = record or {}
    scale = _num(rec.get("step_scale"))
    if not math.isfinite(scale) or scale <= 0:
        return []
    taken = "evaluation" if rec.get("safety") == "off" else f"candidate x{scale:g} "
    return [
        e.get("episode")
        for e in rec.get("evaluation_episodes") or []
        if isinstance(e, dict) and taken in str(e.get("tag", ""))
    ]


def learning_curve(
    checkpoint: dict[str, Any] | None, updates: list[dict[str, Any]]
) -> dict[str, Any]:
    """Exploration-free J on the fixed evaluation seeds: of theta_0 (the checkpoint's initial
    evaluation) and of theta after each update (a rejected update keeps the previous value)."""
    initial = ((checkpoint or {}).get("metadata") or {}).get("initial_evaluation") or {}
    first = _num(initial.get("J_mean")) if initial else math.nan
    values = [first]
    clearance = [_num(initial.get("min_clearance")) if initial else math.nan]
    for u in updates:
        ev = u.get("evaluation_j", math.nan)
        values.append(values[-1] if not math.isfinite(ev) else ev)
        c = u.get("evaluation_min_clearance", math.nan)
        clearance.append(clearance[-1] if not math.isfinite(c) else c)
    return {
        "initial_J": first if math.isfinite(first) else None,
        "J": values,
        "min_clearance": clearance,
        "final_over_initial": values[-1] / first if math.isfinite(first) and first else None,
    }


def _recording_of(
    metrics: list[dict[str, Any]],
    episode: Any,
    policy_index: int | None = None,
    worker: str | None = None,
) -> dict[str, Any] | None:
    """The recorded episode with id ``episode`` of ``worker`` (None: any; records written
    before workers existed name none). A restarted simulator reuses ids (one file each):
    then the one recorded under policy ``policy_index`` (by receive times), else the
    newest."""
    found = [m for m in metrics if m["episode"] == episode and worker in (None, m.get("worker"))]
    same_policy = [m for m in found if m["policy_index"] == policy_index]
    return (same_policy or found or [None])[-1]


def checkpoint_info(
    checkpoint: dict[str, Any] | None, updates: list[dict[str, Any]]
) -> dict[str, Any] | None:
    if checkpoint is None:
        return None
    theta = checkpoint.get("theta")
    info: dict[str, Any] = {
        "update_index": checkpoint.get("update_index"),
        "theta": theta,
        "history_entries": len(checkpoint.get("history") or []),
        # the learner's join of states and policy outputs: gaps, duplicates, failed solves, ...
        "learner_message_counts": (checkpoint.get("metadata") or {}).get("messages"),
    }
    if updates and isinstance(theta, list):
        last = updates[-1]
        info["matches_last_update"] = bool(
            checkpoint.get("update_index") == last["update"]
            and len(theta) == len(last["theta_after"])
            and np.allclose(theta, last["theta_after"], rtol=1e-12, atol=1e-12)
        )
    return info


def final_episode(
    metrics: list[dict[str, Any]], checkpoint: dict[str, Any] | None, n_updates: int
) -> dict[str, Any] | None:
    """The learner's evaluation episode (checkpoint), else the last exploration-free episode
    after the last update, else the last episode; ``evaluation`` says which."""
    evaluation = ((checkpoint or {}).get("metadata") or {}).get("final_evaluation") or {}
    chosen = _recording_of(metrics, evaluation.get("episode"), n_updates, evaluation.get("worker"))
    if chosen is None:
        chosen = next(
            (
                m
                for m in reversed(metrics)
                if m["policy_index"] == n_updates and not m["exploration"]
            ),
            None,
        )
    if chosen is None and metrics:
        chosen = metrics[-1]
    return None if chosen is None else {**chosen, "evaluation": not chosen["exploration"]}
