"""The run report's summary as types: what ``summary.json`` holds, section by section.

:class:`RunSummary` is what ``report.build_report`` computes and ``report.format_summary``
prints; ``to_dict()`` is the JSON (non-finite floats as strings, numpy scalars as Python
numbers). The run's own facts (:class:`RunInfo`) and the counts over every episode and update
(:class:`Totals`) are typed fields; the per-episode metrics, the update rows and the learning
curve are the mappings their modules build (``report_episodes.episode_metrics``,
``report_learning``), the same keys as in the JSON.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def finite(value: Any) -> Any:
    """JSON-safe: non-finite floats as "inf"/"-inf"/"nan" (the checkpoint's convention), numpy
    scalars as Python numbers, containers recursed."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if isinstance(value, float | np.floating) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass(frozen=True)
class RunInfo:
    """The run as ``run.json`` records it (None where the file or the field is missing)."""

    folder: str
    status: str | None = None
    reason: str | None = None
    preset: str | None = None
    mode: str | None = None
    domain_id: int | None = None
    wall_time_s: float | None = None
    started_utc: str | None = None
    finished_utc: str | None = None
    nodes: Mapping[str, Any] | None = None

    @classmethod
    def of(cls, folder: str, status: Mapping[str, Any]) -> RunInfo:
        names = [f.name for f in dataclasses.fields(cls) if f.name != "folder"]
        return cls(folder=folder, **{name: status.get(name) for name in names})


@dataclass(frozen=True)
class Totals:
    """Counts over every recorded episode and every update of the run."""

    episodes: int
    updates: int
    docked: int
    truncated: int
    collisions: int
    solver_failures: int
    sensitivity_invalid: int
    docking_steps_outside_S: int  # noqa: N815 (S: the docking region, as in the paper)
    transitions_used: int
    transitions_excluded: int
    state_steps_missing: int
    state_steps_duplicated: int
    J_consistent: bool  # noqa: N815 (the recorded J equals the learner's, every update)
    messages: Mapping[str, int]

    @classmethod
    def of(
        cls,
        metrics: Sequence[Mapping[str, Any]],
        updates: Sequence[Mapping[str, Any]],
        learner_messages: Mapping[str, int],
    ) -> Totals:
        messages: Counter[str] = Counter(learner_messages)
        for m in metrics:
            messages.update(m["messages"])

        def count(key: str) -> int:
            return int(sum(m[key] for m in metrics))

        return cls(
            episodes=len(metrics),
            updates=len(updates),
            docked=count("success"),
            truncated=count("truncated"),
            collisions=count("collision"),
            solver_failures=count("solver_failures"),
            sensitivity_invalid=count("sensitivity_invalid"),
            docking_steps_outside_S=count("docking_steps_outside_S"),
            transitions_used=int(sum(u["transitions_used"] for u in updates)),
            transitions_excluded=int(sum(u["transitions_excluded"] for u in updates)),
            state_steps_missing=int(sum(m["state_steps"]["missing"] for m in metrics)),
            state_steps_duplicated=int(sum(m["state_steps"]["duplicated"] for m in metrics)),
            J_consistent=all(u["J_consistent"] for u in updates),
            messages=dict(sorted(messages.items())),
        )


@dataclass
class RunSummary:
    """Everything the report says about a run folder (``summary.json``)."""

    run: RunInfo
    config: Mapping[str, Any]
    updates: list[dict[str, Any]]
    learning_curve: Mapping[str, Any]
    episodes: list[dict[str, Any]]
    final_episode: dict[str, Any] | None
    totals: Totals
    workers: Mapping[str, Any]
    recording: Mapping[str, Any] | None
    files: Mapping[str, Any]
    checkpoint: Mapping[str, Any] | None
    software: Mapping[str, Any]
    problems: list[str] = field(default_factory=list)
    figures: list[str] | None = None  # written figures, relative to the run folder

    @property
    def consistent(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        out = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if not (f.name == "figures" and self.figures is None)
        }
        out["run"] = dataclasses.asdict(self.run)
        out["totals"] = dataclasses.asdict(self.totals)
        return finite(out)


__all__ = ["RunInfo", "RunSummary", "Totals", "finite"]
