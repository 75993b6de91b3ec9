"""Watching a running mission: a monitor node and the progress display fed from it.

``MissionMonitor`` subscribes to ``learner_status`` (asv_msgs/LearnerStatus: phase, update,
episode, episodes_of, episode_costs, ...; kept as a dict of its fields,
``asv_learner.learner_status.status_fields``), every worker's ``vessel_state``
(``<ns>/vessel_state``; with ``discover_workers`` also those of workers that join:
``asv_common.workers``) and ``learning_update``; episodes are counted by (worker, episode);
callbacks only update a snapshot under a lock, and the runner's main thread reads it
(``snapshot()``) for the display and the stall check. An exact repeat of the last state
(``asv_common.repeats``: the simulator resends a state without a command) is no progress: it
neither adds its cost again nor counts as activity, so a stalled controller is still a stall.
``ProgressDisplay`` is a tqdm bar over the episodes of the run on a terminal at least
``MIN_BAR_COLUMNS`` wide, and one plain line per finished episode / update otherwise (logs, CI,
a terminal that reports no width: 0 columns would show an empty bar and nothing else).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, TextIO

from rclpy.node import Node

from asv_common import names
from asv_common.qos import reliable_qos
from asv_common.repeats import RepeatFilter
from asv_common.workers import ROOT, find_workers, join_name, normalize_namespace
from asv_learner.learner_phase import LearnerPhase
from asv_learner.learner_status import status_fields
from asv_msgs.msg import LearnerStatus, LearningUpdate, VesselState

MIN_BAR_COLUMNS = 40  # narrower: plain lines instead of the bar


def terminal_columns(stream: TextIO) -> int | None:
    """Width of the terminal ``stream`` writes to; None if it is no terminal."""
    try:
        if not stream.isatty():
            return None
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return None


@dataclass(frozen=True)
class UpdateSummary:
    update: int
    j_estimate: float
    gradient_norm: float
    theta_change: float
    evaluation_j: float = float("nan")  # J of theta_after on the evaluation seeds
    safety: str = ""


@dataclass(frozen=True)
class Snapshot:
    """What the monitor has seen so far (times from ``time.monotonic``)."""

    started: float
    last_activity: float
    first_state: float | None = None
    worker: str | None = None  # namespace of the newest state's worker
    episode: int | None = None
    step: int = 0
    episode_cost: float = 0.0
    docking: bool = False
    episodes_done: int = 0
    last_episode_cost: float | None = None
    last_episode_steps: int | None = None
    last_episode_docked: bool | None = None
    status: dict[str, Any] = field(default_factory=dict)  # the last LearnerStatus, as fields
    updates: tuple[UpdateSummary, ...] = ()

    def idle(self, now: float) -> float:
        return now - self.last_activity


class MissionMonitor(Node):
    def __init__(
        self,
        *,
        context: Any = None,
        node_name: str = "asv_mission_monitor",
        state_topic: str = names.VESSEL_STATE,
        status_topic: str = names.LEARNER_STATUS,
        update_topic: str = names.LEARNING_UPDATE,
        workers: Sequence[str] = ("",),
        discover_workers: bool = True,
        worker_service: str = names.RESET_EPISODE,
    ) -> None:
        super().__init__(node_name, context=context)
        self._lock = threading.Lock()
        now = time.monotonic()
        self._snap = Snapshot(started=now, last_activity=now)
        self._done_episodes: set[tuple[str, int]] = set()
        self._costs: dict[str, tuple[int, float]] = {}  # worker -> (episode, its J so far)
        self._repeats = RepeatFilter()
        self._state_topic, self._worker_service = state_topic, worker_service
        self.workers: list[str] = []
        for ns in workers:
            self._watch(normalize_namespace(ns, self.get_namespace()))
        if discover_workers:
            self.create_timer(0.5, self._discover)
        # latched like the learner's publishers: a late match still delivers the last status
        latched = reliable_qos(100, latched=True)
        self.create_subscription(LearnerStatus, status_topic, self._on_status, latched)
        self.create_subscription(LearningUpdate, update_topic, self._on_update, latched)

    def snapshot(self) -> Snapshot:
        with self._lock:
            return self._snap

    def _watch(self, namespace: str) -> None:
        topic = join_name(namespace, self._state_topic.lstrip("/"))
        self.create_subscription(
            VesselState, topic, lambda m: self._on_state(m, namespace), reliable_qos(1000)
        )
        self.workers.append(namespace)

    def _discover(self) -> None:
        for ns in find_workers(self.get_service_names_and_types(), self._worker_service):
            if ns not in self.workers:
                self._watch(ns)

    def _on_state(self, msg: VesselState, worker: str = ROOT) -> None:
        now = time.monotonic()
        with self._lock:
            if self._repeats.is_repeat(f"state {worker}", msg.episode, msg.step, msg):
                return
            s = self._snap
            episode, so_far = self._costs.get(worker, (None, 0.0))
            cost = (so_far if msg.episode == episode else 0.0) + float(msg.stage_cost)
            self._costs[worker] = (int(msg.episode), cost)
            changes: dict[str, Any] = dict(
                last_activity=now,
                first_state=now if s.first_state is None else s.first_state,
                worker=worker,
                episode=int(msg.episode),
                step=int(msg.step),
                episode_cost=cost,
                docking=msg.mode == VesselState.MODE_DOCKING,
            )
            if msg.done and (worker, msg.episode) not in self._done_episodes:
                self._done_episodes.add((worker, int(msg.episode)))
                changes.update(
                    episodes_done=len(self._done_episodes),
                    last_episode_cost=cost,
                    last_episode_steps=int(msg.step),
                    last_episode_docked=bool(msg.terminated),
                )
            self._snap = replace(s, **changes)

    def _on_status(self, msg: LearnerStatus) -> None:
        status = status_fields(msg)
        with self._lock:
            self._snap = replace(self._snap, status=status, last_activity=time.monotonic())

    def _on_update(self, msg: LearningUpdate) -> None:
        before, after = list(msg.theta_before), list(msg.theta_after)
        change = (
            math.sqrt(sum((a - b) ** 2 for a, b in zip(after, before, strict=False)))
            if len(before) == len(after)
            else math.nan
        )
        summary = UpdateSummary(
            int(msg.update_index),
            float(msg.j_estimate),
            float(msg.gradient_norm),
            change,
            float(msg.evaluation_j),
            str(msg.safety),
        )
        with self._lock:
            s = self._snap
            self._snap = replace(s, updates=(*s.updates, summary), last_activity=time.monotonic())


def _fmt(value: Any, spec: str = ".4g") -> str:
    try:
        return format(float(value), spec)
    except (TypeError, ValueError):
        return "-"


class ProgressDisplay:
    """Progress over ``total_episodes`` episodes of ``updates`` updates."""

    def __init__(
        self, total_episodes: int, updates: int, *, stream: TextIO | None = None, bar: bool = True
    ) -> None:
        self.stream = stream or sys.stderr
        self.updates = updates
        self.total = total_episodes
        self._bar = None
        self._episodes_done = 0
        self._updates_done = 0
        columns = terminal_columns(self.stream) if bar else None
        if columns is not None and columns >= MIN_BAR_COLUMNS:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total_episodes,
                unit="episode",
                file=self.stream,
                dynamic_ncols=True,
                smoothing=0.0,  # remaining time from the average episode so far
                bar_format="{n_fmt}/{total_fmt} episodes |{bar}| {elapsed}<{remaining} {desc}",
            )

    def describe(self, snap: Snapshot) -> str:
        status = snap.status
        phase = status.get("phase")
        update = status.get("update", len(snap.updates) + 1)
        of = status.get("episodes_of") or None  # 0: not known
        if phase == LearnerPhase.COLLECTING:
            text = f"update {update}/{self.updates} episode {status.get('episode', '?')}"
            text += f"/{of}" if of is not None else ""
        elif phase == LearnerPhase.UPDATING:
            text = f"update {update}/{self.updates}: computing"
        elif phase == LearnerPhase.EVALUATING:
            text = f"update {update}/{self.updates} evaluation episode {status.get('episode', '?')}"
            text += f"/{of}" if of is not None else ""
        else:
            text = f"[{phase or LearnerPhase.STARTING}]"
        text += f" step {snap.step} J {_fmt(snap.episode_cost, '.1f')}"
        if snap.updates:
            text += f" | last J {_fmt(snap.updates[-1].evaluation_j)}"
        return text

    def refresh(self, snap: Snapshot) -> None:
        if self._bar is not None:
            self._bar.set_description_str(self.describe(snap), refresh=False)
            self._bar.update(snap.episodes_done - self._bar.n)
            self._bar.refresh()
        else:
            if snap.episodes_done > self._episodes_done:
                outcome = "docked" if snap.last_episode_docked else "not docked"
                self._line(
                    f"episode {snap.episodes_done}/{self.total} done: {outcome}, "
                    f"K = {snap.last_episode_steps}, J = {_fmt(snap.last_episode_cost, '.2f')}"
                )
            for u in snap.updates[self._updates_done :]:
                self._line(
                    f"update {u.update}: J = {_fmt(u.evaluation_j)} on the evaluation seeds "
                    f"(batch {_fmt(u.j_estimate)}), |dtheta| = {_fmt(u.theta_change)}, "
                    f"safety {u.safety[:60] or '-'}"
                )
        self._episodes_done = snap.episodes_done
        self._updates_done = len(snap.updates)

    def message(self, text: str) -> None:
        """A line that does not break the bar."""
        if self._bar is not None:
            self._bar.write(f"mission: {text}", file=self.stream)
        else:
            self._line(text)

    def _line(self, text: str) -> None:
        print(f"mission: {text}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


__all__ = [
    "MIN_BAR_COLUMNS",
    "MissionMonitor",
    "ProgressDisplay",
    "Snapshot",
    "UpdateSummary",
    "terminal_columns",
]
