"""The mission runner's supervision, shared by its two back ends (separate processes,
``mission_processes``; one process, ``mission_in_process``): the signals it stops on, a run's
:class:`Outcome` and exit codes, and the :class:`Supervisor` loop that shows progress, watches
for a stall and asks the back end whether the run is over (docs/mission.md)."""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from asv_bringup.managed import BringUpFailure
from asv_bringup.presets import MissionConfig
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_learner.learner_phase import LearnerPhase

EXIT_CODES = {"completed": 0, "failed": 1, "interrupted": 130}
POLL = 0.2  # s between two looks at the children and the monitor


# --- signals -------------------------------------------------------------------------------
class Interrupts:
    """SIGINT/SIGTERM/SIGHUP set a flag the runner polls (installed in the main thread)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self) -> None:
        self.received: str | None = None
        self._previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        if self.received is None:
            self.received = signal.Signals(signum).name

    @contextlib.contextmanager
    def installed(self) -> Iterator[Interrupts]:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handler)
        try:
            yield self
        finally:
            for sig, handler in self._previous.items():
                signal.signal(sig, handler)


@dataclass
class Outcome:
    status: str  # completed, failed, interrupted
    reason: str
    details: list[str] = field(default_factory=list)
    learner_lost: list[dict[str, Any]] = field(default_factory=list)  # at the run's end


def total_episodes(cfg: LearnerNodeConfig) -> tuple[int, int]:
    """Episodes the learner runs when no step needs shortening (each halving of an unsafe
    step adds one evaluation), and its updates."""
    per_update = cfg.batch_episodes() + cfg.evaluation_episodes
    total = cfg.updates * per_update + cfg.evaluation_episodes + int(cfg.final_evaluation)
    return total, cfg.updates


class Supervisor:
    """The loop both modes share: progress, stall detection, interrupts, node checks."""

    def __init__(
        self, monitor: Any, mission: MissionConfig, interrupts: Interrupts, display: Any
    ) -> None:
        self.monitor = monitor
        self.mission = mission
        self.interrupts = interrupts
        self.display = display
        self.started = time.monotonic()
        self.learner_lost: dict[str, dict[str, Any]] = {}  # worker -> the learner's last word

    def stalled(self) -> Outcome | None:
        snap = self.monitor.snapshot()
        now = time.monotonic()
        if snap.first_state is None and now - self.started > self.mission.startup_timeout:
            return Outcome(
                "failed",
                f"stall: no vessel state within startup_timeout = {self.mission.startup_timeout} s",
            )
        if snap.first_state is not None and snap.idle(now) > self.mission.stall_timeout:
            where = f"episode {snap.episode} step {snap.step}, learner {snap.status}"
            lost = learner_lost_workers(snap.status)
            named = "; workers lost: " + ", ".join(f"{w['worker']} ({w['reason']})" for w in lost)
            return Outcome(
                "failed",
                f"stall: no vessel state or learner status for {self.mission.stall_timeout} s "
                f"({where})" + (named if lost else ""),
            )
        return None

    def run(self, check: Callable[[], Outcome | None]) -> Outcome:
        while True:
            for lost in learner_lost_workers(self.monitor.snapshot().status):
                self.learner_lost[lost["worker"]] = lost  # every one lost during the run
            if self.interrupts.received:
                return Outcome("interrupted", f"{self.interrupts.received} received by the runner")
            outcome = check()
            if outcome is not None:
                return outcome
            self.display.refresh(self.monitor.snapshot())
            outcome = self.stalled()
            if outcome is not None:
                return outcome
            time.sleep(POLL)


def learner_lost_workers(status: dict[str, Any]) -> list[dict[str, Any]]:
    """The workers a learner status names as lost, with why and in which update (the runner
    collects them over the run into run.json ``learner_workers_lost``): a worker cut off by
    the network is lost to the learner, not to the runner, whose processes of it (if any) are
    still alive."""
    workers = status.get("lost_workers") or []
    reasons = status.get("lost_reasons") or []
    updates = status.get("lost_in_update") or []
    return [
        {
            "worker": str(w),
            "reason": str(reasons[i]) if i < len(reasons) else "",
            "update": int(updates[i]) if i < len(updates) else None,
        }
        for i, w in enumerate(workers)
    ]


READY = Outcome("ready", "every node is up")  # ends the start-up wait, not the run


def learner_outcome(phase: str | None, error: str | None, code: int | None) -> Outcome:
    if phase == LearnerPhase.DONE and code in (0, None):
        return Outcome("completed", "the learner completed every update")
    reason = f"the learner stopped in phase {phase!r}"
    if code not in (None, 0):
        reason += f" with exit code {code}"
    return Outcome("failed", reason + (f": {error}" if error else ""))


def bring_up_failed(failure: BringUpFailure) -> Outcome:
    return Outcome("failed", failure.reason, failure.details)


def spin_in_thread(executor: Any) -> tuple[threading.Thread, list[BaseException]]:
    errors: list[BaseException] = []

    def spin() -> None:
        try:
            executor.spin()
        except BaseException as exc:  # reported by the supervisor
            errors.append(exc)

    thread = threading.Thread(target=spin, name="asv-mission-spin", daemon=True)
    thread.start()
    return thread, errors


__all__ = [
    "EXIT_CODES",
    "READY",
    "Interrupts",
    "Outcome",
    "Supervisor",
    "bring_up_failed",
    "learner_lost_workers",
    "learner_outcome",
    "spin_in_thread",
    "total_episodes",
]
