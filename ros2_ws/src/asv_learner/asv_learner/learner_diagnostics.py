"""The learner node's DiagnosticStatus (``/diagnostics``, docs/standard-topics.md).

Levels: ERROR when the run failed (phase ``error``); WARN when a worker was lost or messages
were dropped as gaps, duplicates or invalid since the last report (the run goes on: the
episode is run again); OK otherwise. Values: the phase, update, episode and the collectors'
message counts."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from asv_common import standard_msgs as sm
from asv_learner.learner_phase import LearnerPhase

TROUBLE = ("gaps", "duplicates", "invalid")


def learner_diagnostic(
    name: str,
    hardware_id: str,
    status: Mapping[str, Any],
    counters: Mapping[str, int],
    counters_before: Mapping[str, int],
    lost_workers: Mapping[str, Any],
) -> Any:
    phase = str(status.get("phase", LearnerPhase.STARTING))
    values: dict[str, Any] = {
        k: status[k] for k in ("phase", "update", "updates", "episode", "of") if k in status
    }
    values.update(counters)
    values["lost_workers"] = ", ".join(sorted(lost_workers)) or "none"
    new = {k: counters.get(k, 0) - counters_before.get(k, 0) for k in TROUBLE}
    new = {k: n for k, n in new.items() if n > 0}
    progress = f"update {status.get('update', 0)}/{status.get('updates', '?')}"
    if phase == LearnerPhase.ERROR:
        level, message = sm.ERROR, f"error: {status.get('error', 'unknown')}"
    elif lost_workers:
        level, message = sm.WARN, f"{phase}, {progress}; lost: {values['lost_workers']}"
    elif new:
        level = sm.WARN
        message = f"{phase}, {progress}; " + ", ".join(f"{k} {n}" for k, n in new.items())
    else:
        level, message = sm.OK, f"{phase}, {progress}"
    return sm.diagnostic_status(name, level, message, values, hardware_id)


__all__ = ["learner_diagnostic"]
