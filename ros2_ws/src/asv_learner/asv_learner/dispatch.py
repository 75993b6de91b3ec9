"""Episode specs handed to idle workers, ROS-free: one thread per worker, results by index.

:func:`dispatch` runs ``jobs`` (any items, e.g. :class:`~asv_learner.rollout.EpisodeSpec`)
with ``execute(worker, index, job)`` on the workers ``available()`` returns, which it asks
again while it runs: a worker that appears mid-run (started by hand on another host) gets a
thread and takes the next job. Each worker's thread takes the next job from one queue in
job order, so an idle worker is never left waiting while a job is queued.

- ``execute`` raising :class:`WorkerLost`: the worker is dropped from this dispatch (the
  caller decides whether it ever comes back) and its job goes to the front of the queue, so
  the next idle worker runs it again. Nothing is lost: every job ends with exactly one
  result.
- any other exception is fatal: the other workers finish (or abandon, via ``should_stop``)
  their current job, no new job starts, and it is raised to the caller.
- no worker left while jobs remain, for ``no_worker_timeout`` s: :class:`NoWorkerLeft`.

The results come back in job order, whichever worker ran which job, so a result that is a
function of its job alone (an episode of a spec) makes the whole batch independent of W.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Generic, TypeVar

J = TypeVar("J")
R = TypeVar("R")
W = TypeVar("W", bound=Hashable)


class WorkerLost(Exception):
    """A worker cannot go on (died, stalled, stopped answering): its job goes to another.
    ``details``: what the caller wants to keep of the abandoned attempt (e.g. its records)."""

    def __init__(self, message: str, details: object = None) -> None:
        super().__init__(message)
        self.details = details


class NoWorkerLeft(RuntimeError):
    """Jobs remain and no worker has been available for ``no_worker_timeout`` s."""


class DispatchStopped(Exception):
    """``should_stop()`` became true before every job had its result."""


@dataclass
class DispatchReport(Generic[W]):
    """Who ran what: the worker of each job's result and the workers lost, with why."""

    ran_on: dict[int, W] = field(default_factory=dict)
    lost: list[tuple[W, int, str]] = field(default_factory=list)  # (worker, job index, why)


class _Run(Generic[J, R, W]):
    def __init__(self, jobs: Sequence[J]) -> None:
        self.cond = threading.Condition()
        self.queue: deque[int] = deque(range(len(jobs)))
        self.results: dict[int, R] = {}
        self.total = len(jobs)
        self.fatal: BaseException | None = None
        self.report: DispatchReport[W] = DispatchReport()
        self.threads: dict[W, threading.Thread] = {}
        self.dropped: set[W] = set()

    @property
    def finished(self) -> bool:
        return len(self.results) == self.total or self.fatal is not None

    def next_job(self, stop: Callable[[], bool]) -> int | None:
        with self.cond:
            while not self.queue and not self.finished and not stop():
                self.cond.wait(0.05)
            if self.finished or stop() or not self.queue:
                return None
            return self.queue.popleft()


def dispatch(
    jobs: Sequence[J],
    execute: Callable[[W, int, J], R],
    available: Callable[[], Sequence[W]],
    *,
    no_worker_timeout: float,
    should_stop: Callable[[], bool] = lambda: False,
    poll: float = 0.05,
    report: DispatchReport[W] | None = None,
) -> list[R]:
    """The results of ``jobs`` in their order (see the module docstring). ``report``, when
    given, is filled in (also when the dispatch raises)."""
    run: _Run[J, R, W] = _Run(jobs)
    if report is not None:
        run.report = report

    def stop() -> bool:
        return should_stop() or run.fatal is not None

    def work(worker: W) -> None:
        while True:
            index = run.next_job(stop)
            if index is None:
                return
            try:
                result = execute(worker, index, jobs[index])
            except WorkerLost as exc:
                with run.cond:
                    run.queue.appendleft(index)
                    run.dropped.add(worker)
                    run.report.lost.append((worker, index, str(exc)))
                    run.cond.notify_all()
                return
            except BaseException as exc:  # fatal: reported to the caller
                with run.cond:
                    if run.fatal is None:
                        run.fatal = exc
                    run.queue.appendleft(index)
                    run.cond.notify_all()
                return
            with run.cond:
                run.results[index] = result
                run.report.ran_on[index] = worker
                run.cond.notify_all()

    idle_since: float | None = None
    try:
        while True:
            with run.cond:
                if run.fatal is not None:
                    raise run.fatal
                if len(run.results) == run.total:
                    break
            if should_stop():
                raise DispatchStopped
            for worker in available():
                if worker not in run.threads and worker not in run.dropped:
                    thread = threading.Thread(
                        target=work, args=(worker,), name=f"dispatch-{worker}", daemon=True
                    )
                    run.threads[worker] = thread
                    thread.start()
            alive = [t for t in run.threads.values() if t.is_alive()]
            if alive:
                idle_since = None
            elif run.queue:
                now = time.monotonic()
                idle_since = now if idle_since is None else idle_since
                if now - idle_since >= no_worker_timeout:
                    lost = ", ".join(f"{w} ({why})" for w, _, why in run.report.lost) or "none"
                    raise NoWorkerLeft(
                        f"{len(run.queue)} episode(s) left and no worker for "
                        f"{no_worker_timeout:g} s (lost: {lost})"
                    )
            with run.cond:
                run.cond.wait(poll)
    finally:
        with run.cond:
            if len(run.results) < run.total and run.fatal is None:
                run.fatal = DispatchStopped()  # ends the other threads' loops
            run.cond.notify_all()
        for thread in run.threads.values():
            thread.join()
    return [run.results[i] for i in range(run.total)]


__all__ = ["DispatchReport", "DispatchStopped", "NoWorkerLeft", "WorkerLost", "dispatch"]
