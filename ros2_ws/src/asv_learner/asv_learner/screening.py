"""Whether an episode joined from messages can be learned from, and if not why (ROS-free).

An episode is not used, with its reason in its record, when it has no messages, no done state
(cut off by a timeout or abandoned), a missing stage cost or a transition slot without its
messages (gap) or with a malformed message (incomplete), was collected with a theta other than
the one asked for, saw theta change during the episode, or has no usable transition; the
learner also gives up an episode whose worker was lost under it. Failed solves
(solver_status != 0 or sensitivity_valid false) exclude only their own transition: the episode
is used and J still counts their stage costs.

``screen_episode`` returns a :class:`Screening`: the reason as an :class:`EpisodeExclusion`
(what code compares) and its text (what a person reads, in the logs and the records).
Transition slots have their own reasons, :class:`~asv_learner.transitions.ExclusionReason`.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike

from asv_learner.transitions import Episode, ExclusionReason


class EpisodeExclusion(StrEnum):
    """Why a whole episode was not used."""

    NO_MESSAGES = "no_messages"  # nothing arrived for it
    NO_SENSITIVITY = "no_sensitivity"  # offline: states recorded without the policy's messages
    CUT_OFF = "cut_off"  # no done state: a timeout, or abandoned
    INCOMPLETE = "incomplete"  # a stage cost or a transition slot's messages missing/invalid
    OTHER_THETA = "other_theta"  # collected with a theta other than the one asked for
    THETA_CHANGED = "theta_changed"  # theta changed during the episode
    NO_TRANSITION = "no_transition"  # every solve failed
    WORKER_LOST = "worker_lost"  # its worker stopped answering during the episode


@dataclass(frozen=True)
class Screening:
    """The verdict on one episode: ``reason`` None when it can be learned from."""

    reason: EpisodeExclusion | None = None
    text: str = ""

    @property
    def used(self) -> bool:
        return self.reason is None

    def __bool__(self) -> bool:  # true when the episode is excluded, as its text was
        return self.reason is not None

    def __str__(self) -> str:
        return self.text

    @classmethod
    def excluded(cls, reason: EpisodeExclusion, text: str) -> Screening:
        return cls(EpisodeExclusion(reason), text)


USABLE = Screening()


def slot_reasons(episode: Episode) -> Counter[str]:
    """Why each transition slot without a transition has none (one reason per slot)."""
    excluded = set(episode.excluded_steps)
    reasons: dict[int, str] = {}
    for e in episode.exclusions:
        if e.step in excluded and e.reason in (
            ExclusionReason.FAILED_SOLVE,
            ExclusionReason.GAP,
            ExclusionReason.INVALID,
        ):
            if reasons.get(e.step) != ExclusionReason.FAILED_SOLVE.value:
                reasons[e.step] = e.reason.value
    for k in excluded:
        reasons.setdefault(k, ExclusionReason.GAP.value)
    return Counter(reasons.values())


def screen_episode(episode: Episode, seen_theta: ArrayLike | None, theta: ArrayLike) -> Screening:
    """USABLE if the episode can be learned from, else why not (see the module docstring)."""
    out = Screening.excluded
    if episode.length == 0:
        return out(EpisodeExclusion.NO_MESSAGES, "no messages")
    if not episode.finished:
        return out(EpisodeExclusion.CUT_OFF, "cut off: no done state (timeout or abandoned)")
    if not episode.complete:
        missing = int(np.sum(~np.isfinite(episode.stage_costs)))
        return out(EpisodeExclusion.INCOMPLETE, f"incomplete: {missing} stage cost(s) missing")
    slots = slot_reasons(episode)
    bad = slots[ExclusionReason.GAP.value] + slots[ExclusionReason.INVALID.value]
    if bad:
        return out(
            EpisodeExclusion.INCOMPLETE,
            f"incomplete: {bad} transition slot(s) with missing or invalid messages",
        )
    if seen_theta is not None:
        seen = np.asarray(seen_theta, dtype=float)
        if seen.shape != np.shape(theta) or not np.array_equal(seen, np.asarray(theta, float)):
            return out(
                EpisodeExclusion.OTHER_THETA, "collected with a theta other than theta_before"
            )
    if len(episode.theta_versions) > 1:
        versions = sorted(episode.theta_versions)
        return out(
            EpisodeExclusion.THETA_CHANGED,
            f"theta changed during the episode (theta versions {versions})",
        )
    if not episode.transitions:
        return out(EpisodeExclusion.NO_TRANSITION, "no usable transition (every solve failed)")
    return USABLE


__all__ = ["USABLE", "EpisodeExclusion", "Screening", "screen_episode", "slot_reasons"]
