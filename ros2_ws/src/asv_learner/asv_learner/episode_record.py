"""The record of one episode the learner ran (an update's record, the checkpoint, the
summary), with its screening."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from asv_learner.performance import episode_performance
from asv_learner.screening import USABLE, EpisodeExclusion, Screening, slot_reasons
from asv_learner.transitions import Episode, ExclusionReason


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode the learner ran (an update's record, the checkpoint, the summary): its id
    on its worker, length and ending, J, transitions and the slots excluded by reason,
    whether it was used (else why not), and the spec it ran for (seed, tag, worker)."""

    episode: int
    length: int
    terminated: bool
    truncated: bool
    J: float
    transitions: int
    slots_excluded: Mapping[str, int]
    duplicates: int
    theta_versions: tuple[int, ...]
    used: bool
    excluded_reason: str  # the screening's text, "" when used
    seed: int | None = None
    tag: str = ""
    worker: str = ""
    exclusion: EpisodeExclusion | None = None  # the screening's reason, None when used

    @classmethod
    def of(
        cls,
        episode: Episode,
        gamma: float,
        screening: Screening = USABLE,
        **spec: Any,
    ) -> EpisodeRecord:
        """The record of a joined episode and its screening; ``spec``: seed, tag and worker."""
        return cls(
            episode=episode.episode,
            length=episode.length,
            terminated=episode.terminated,
            truncated=episode.truncated,
            J=episode_performance(episode, gamma) if episode.length else float("nan"),
            transitions=len(episode.transitions),
            slots_excluded=dict(slot_reasons(episode)),
            duplicates=episode.count(ExclusionReason.DUPLICATE),
            theta_versions=tuple(sorted(episode.theta_versions)),
            used=screening.used,
            excluded_reason=str(screening),
            exclusion=screening.reason,
            **spec,
        )

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["theta_versions"] = list(self.theta_versions)  # JSON: a list
        return out


__all__ = ["EpisodeRecord"]
