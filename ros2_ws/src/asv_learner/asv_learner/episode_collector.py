"""The thread-safe join of a worker's two message streams into episodes
(:class:`EpisodeCollector`, on the core's :class:`TransitionAssembler`), with each episode's
safety figures, and the :class:`~asv_learner.rollout.EpisodeOutcome` of a joined episode."""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from asv_common.repeats import RepeatFilter
from asv_learner.assembler import TransitionAssembler
from asv_learner.message_adapters import feed_sensitivity, feed_state
from asv_learner.performance import episode_performance
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.transitions import Episode, ExclusionReason

FloatArray = NDArray[np.float64]


class EpisodeStalled(Exception):
    """An episode that started stopped moving: no new message of it for ``seconds``
    (``episode``: what arrived, finalised as it is)."""

    def __init__(self, episode: Episode, seconds: float) -> None:
        super().__init__(
            f"episode {episode.episode} stalled: no new message for {seconds:g} s "
            f"(at {episode.length} step(s))"
        )
        self.episode = episode
        self.seconds = seconds


@dataclass
class EpisodeSafety:
    """Min obstacle clearance and docking steps outside S over an episode's VesselStates
    (their ``clearance``, ``mode`` and ``in_safe_region`` fields); a repeated step counts once."""

    min_clearance: float = float("inf")
    docking_steps: int = 0
    docking_steps_outside_s: int = 0
    steps: set[int] = field(default_factory=set)

    def add(self, msg: Any) -> None:
        step = int(msg.step)
        if step in self.steps:
            return
        self.steps.add(step)
        self.min_clearance = min(self.min_clearance, float(msg.clearance))
        if int(msg.mode) == 1:  # VesselState.MODE_DOCKING
            self.docking_steps += 1
            self.docking_steps_outside_s += int(not bool(msg.in_safe_region))

    def copy(self) -> EpisodeSafety:
        return EpisodeSafety(
            self.min_clearance, self.docking_steps, self.docking_steps_outside_s, set(self.steps)
        )


class EpisodeCollector:
    """Thread-safe join of the two message streams into episodes (keyed by episode, step).

    Callbacks call :meth:`on_state` / :meth:`on_sensitivity`; a worker waits for an episode
    with :meth:`wait_episode`. The theta of each episode's first policy output is kept, so a
    batch can be checked against the theta it was meant to be collected with. An exact repeat
    of a stream's last message (``asv_common.repeats``: the stack resends a message a subscriber
    may have missed) is one message: counted in ``repeats``, not given to the assembler.
    """

    def __init__(self, *, bootstrap_truncated: bool = False, max_pending: int = 8) -> None:
        self._cond = threading.Condition()
        self._assembler = TransitionAssembler(
            bootstrap_truncated=bootstrap_truncated, max_pending=max_pending
        )
        self._finished: dict[int, Episode] = {}
        self._theta: dict[int, tuple[int, FloatArray, int]] = {}  # episode -> (step, theta, v)
        self._policy_seen: set[int] = set()
        self._safety: dict[int, EpisodeSafety] = {}
        self._last_message: dict[int, float] = {}  # episode -> monotonic time of its newest
        self._repeats = RepeatFilter()
        self.messages: Counter[str] = Counter({"repeats": 0})

    def _repeat(self, stream: str, msg: Any) -> bool:
        if self._repeats.is_repeat(stream, int(msg.episode), int(msg.step), msg):
            self.messages["repeats"] += 1
            return True
        return False

    def on_state(self, msg: Any) -> None:
        with self._cond:
            if self._repeat("state", msg):
                return
            self.messages["states"] += 1
            self._last_message[int(msg.episode)] = time.monotonic()
            feed_state(self._assembler, msg)
            self._safety.setdefault(int(msg.episode), EpisodeSafety()).add(msg)
            self._collect()

    def safety(self, episode: int) -> EpisodeSafety:
        """The safety figures of an episode's states received so far."""
        with self._cond:
            return self._safety.get(episode, EpisodeSafety()).copy()

    def on_sensitivity(self, msg: Any) -> None:
        with self._cond:
            if self._repeat("policy", msg):
                return
            self.messages["policy_outputs"] += 1
            episode, step = int(msg.episode), int(msg.step)
            self._last_message[episode] = time.monotonic()
            self._policy_seen.add(episode)
            known = self._theta.get(episode)
            if known is None or step < known[0]:
                theta = np.asarray(msg.theta, dtype=float).copy()
                self._theta[episode] = (step, theta, int(msg.theta_version))
            feed_sensitivity(self._assembler, msg)
            self._collect()

    def _collect(self) -> None:
        done = self._assembler.pop_episodes()
        for episode in done:
            self._finished[episode.episode] = episode
        if done:
            self._cond.notify_all()

    def first_theta(self, episode: int) -> FloatArray | None:
        """theta of the episode's earliest policy output (None if none arrived)."""
        with self._cond:
            entry = self._theta.get(episode)
            return None if entry is None else entry[1].copy()

    def has_policy_output(self, episode: int) -> bool:
        with self._cond:
            return episode in self._policy_seen

    def wait_episode(
        self,
        episode: int,
        timeout: float,
        *,
        start_timeout: float | None = None,
        stall_timeout: float | None = None,
        should_stop: Callable[[], bool] = lambda: False,
    ) -> Episode | None:
        """The finished episode; on ``timeout`` it is finalised as it is (cut off, missing
        messages become gaps). None if no policy output of it arrived within
        ``start_timeout`` (the start was lost) or ``should_stop()`` became true. Once it has
        started, ``stall_timeout`` s without a new message of it (repeats do not count) raise
        :class:`EpisodeStalled` with the episode finalised as it is."""
        start = time.monotonic()
        with self._cond:
            while episode not in self._finished:
                now = time.monotonic()
                if should_stop():
                    return None
                started = episode in self._policy_seen
                if start_timeout is not None and not started and now - start >= start_timeout:
                    self._drop(episode)
                    return None
                if now - start >= timeout:
                    return self._finalize(episode)
                last = max(start, self._last_message.get(episode, start))
                if stall_timeout is not None and started and now - last >= stall_timeout:
                    raise EpisodeStalled(self._finalize(episode), stall_timeout)
                self._cond.wait(timeout=0.05)
            return self._finished.pop(episode)

    def _finalize(self, episode: int) -> Episode:
        if episode in self._assembler.pending_episodes:
            return self._assembler.finalize(episode)
        return Episode(episode=episode, transitions=(), stage_costs=np.zeros(0))

    def _drop(self, episode: int) -> None:
        """Give up on an episode that never started: kept for abandon_others to report."""
        if episode in self._assembler.pending_episodes:
            self._finished[episode] = self._assembler.finalize(episode)

    def abandon_others(self, keep: int) -> list[Episode]:
        """Finalise every pending or finished episode but ``keep`` (e.g. after a reset whose
        first response was lost) and return them, so they are reported, not silently used."""
        with self._cond:
            pending = [e for e in self._assembler.pending_episodes if e != keep]
            out = [self._assembler.finalize(e) for e in pending]
            out += [self._finished.pop(e) for e in list(self._finished) if e != keep]
            return out

    def id_reused(self, episode: int) -> bool:
        """Whether ``episode``, the id a reset just returned, was used before: an id already
        finalised (not the new episode completing early) or below one seen. Episode ids only
        increase within one simulator, so the simulator restarted."""
        with self._cond:
            finalised = set(self._assembler.finalised_episodes)
            known = {*self._assembler.pending_episodes, *finalised, *self._policy_seen}
            if any(e > episode for e in known):
                return True
            return episode in finalised and episode not in self._finished

    def forget_from(self, episode: int) -> list[int]:
        """Forget the episodes with ids >= ``episode`` (a restarted simulator reuses them):
        pending ones are finalised and kept for :meth:`abandon_others` to report; their
        finalised marks and first theta are dropped, so new messages with those ids make new
        episodes. Returns the finalised ids forgotten."""
        with self._cond:
            for e in [e for e in self._assembler.pending_episodes if e >= episode]:
                self._finished[e] = self._assembler.finalize(e)
            for e in [e for e in self._theta if e >= episode]:
                del self._theta[e]
            for e in [e for e in self._safety if e >= episode]:
                del self._safety[e]
            for e in [e for e in self._last_message if e >= episode]:
                del self._last_message[e]
            self._policy_seen = {e for e in self._policy_seen if e < episode}
            return self._assembler.forget_from(episode)

    @property
    def counters(self) -> dict[str, int]:
        """The assembler's counts (gaps, duplicates, out_of_order, ...) and messages seen."""
        with self._cond:
            return {**self._assembler.counters.as_dict(), **self.messages}

    def finalize_all(self) -> list[Episode]:
        """Every finished and pending episode, sorted by episode id (offline use)."""
        with self._cond:
            out = list(self._finished.values()) + self._assembler.finalize_all()
            self._finished.clear()
            return sorted(out, key=lambda e: e.episode)


def outcome_from_episode(
    spec: EpisodeSpec, episode: Episode, safety: EpisodeSafety, wall_time: float = 0.0
) -> EpisodeOutcome:
    """The EpisodeOutcome of an episode joined from messages (what the ROS-free runner returns
    for the same spec); the transitions are kept when the spec asks for them."""
    failures = episode.count(ExclusionReason.FAILED_SOLVE)
    return EpisodeOutcome(
        spec=spec,
        cost=episode_performance(episode, 1.0),
        steps=episode.length,
        docked=episode.terminated,
        truncated=episode.truncated,
        min_clearance=safety.min_clearance,
        docking_steps_outside_s=safety.docking_steps_outside_s,
        solver_failures=failures,
        cost_terms={},
        docking_steps=safety.docking_steps,
        wall_time=wall_time,
        episode=episode if spec.transitions else None,
    )


__all__ = ["EpisodeCollector", "EpisodeSafety", "EpisodeStalled", "outcome_from_episode"]
