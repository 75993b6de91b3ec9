"""The learner's status as its typed message ``asv_msgs/LearnerStatus`` (topic
``learner_status``; reliable, latched).

The learner node keeps its status as a mapping (``LearnerNode.status``: what its diagnostics
and tests read) and publishes it whole at every change: ``status_message`` builds the message
from that mapping, ``status_fields`` turns a received message back into a plain dict keyed by
the message's field names (what the mission's monitor keeps). Unknown numbers are NaN, an
unknown count 0, unknown text "" -- the message has no optional fields. No rclpy here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from asv_learner.learner_phase import PHASES, LearnerPhase
from asv_msgs.msg import LearnerStatus

#: the learner's message counts the status carries (``LearnerNode.counters`` keys)
MESSAGE_COUNTS = ("gaps", "duplicates", "out_of_order", "late")


def _float(value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        return math.nan
    return out


def _floats(values: Any) -> list[float]:
    return [_float(v) for v in values or []]


def _count(value: Any) -> int:
    return int(value) if isinstance(value, int | float) and value >= 0 else 0


def status_message(status: Mapping[str, Any], stamp: Any = None) -> LearnerStatus:
    """The message of the learner's status mapping (keys ``phase``, ``update``, ``updates``,
    ``episode``, ``of``, ``worker``, ``J`` -- this update's episode costs, or in phase done
    each update's batch mean --, ``J_evaluation``, ``final_J``, ``workers``, ``lost`` /
    ``lost_workers``, ``error``, ``messages``); ``stamp`` (builtin_interfaces/Time) in the
    header."""
    msg = LearnerStatus()
    if stamp is not None:
        msg.header.stamp = stamp
    phase = str(status.get("phase", LearnerPhase.STARTING))
    msg.phase = phase
    msg.update = _count(status.get("update"))
    msg.updates = _count(status.get("updates"))
    msg.episode = _count(status.get("episode"))
    msg.episodes_of = _count(status.get("of"))
    msg.worker = str(status.get("worker") or "")
    costs = _floats(status.get("J"))
    if phase == LearnerPhase.DONE:
        msg.update_j = costs
    else:
        msg.episode_costs = costs
    msg.evaluation_j = _floats(status.get("J_evaluation"))
    final = status.get("final_J")
    msg.final_j = math.nan if final is None else _float(final)
    msg.workers = [str(w) for w in status.get("workers") or []]
    lost: Sequence[Mapping[str, Any]] = status.get("lost") or [
        {"worker": w} for w in status.get("lost_workers") or []
    ]
    msg.lost_workers = [str(entry.get("worker", "")) for entry in lost]
    msg.lost_reasons = [str(entry.get("reason") or "") for entry in lost]
    msg.lost_in_update = [_count(entry.get("update")) for entry in lost]
    msg.error = str(status.get("error") or "")
    counts = status.get("messages") or {}
    for key in MESSAGE_COUNTS:
        setattr(msg, key, _count(counts.get(key)))
    return msg


def status_fields(msg: LearnerStatus) -> dict[str, Any]:
    """A received status as a plain dict keyed by the message's field names (arrays as lists,
    the header's stamp as ``stamp_ns``)."""
    out: dict[str, Any] = {
        "stamp_ns": int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    }
    for name in msg.get_fields_and_field_types():
        if name == "header":
            continue
        value = getattr(msg, name)
        out[name] = list(value) if not isinstance(value, str | int | float) else value
    return out


__all__ = ["MESSAGE_COUNTS", "PHASES", "status_fields", "status_message"]
