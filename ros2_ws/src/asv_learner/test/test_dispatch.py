"""The dispatcher (ROS-free): idle workers take the next job, results in job order, a lost
worker's job runs again elsewhere (nothing lost or duplicated), a worker that joins mid-run is
used, no worker left is an error, a fatal error stops the dispatch."""

from __future__ import annotations

import threading
import time
from collections import Counter

import pytest

from asv_learner.dispatch import (
    DispatchReport,
    DispatchStopped,
    NoWorkerLeft,
    WorkerLost,
    dispatch,
)


class Pool:
    """Workers as names; ``execute`` squares a job, ``delay`` s per job, and records who
    ran what; a worker listed in ``fail_after`` raises WorkerLost at its job after that many
    it completed."""

    def __init__(self, workers: list[str], delay: float = 0.01) -> None:
        self.workers = list(workers)
        self.delay = delay
        self.fail_after: dict[str, int] = {}
        self.ran: list[tuple[str, int]] = []
        self.lock = threading.Lock()

    def available(self) -> list[str]:
        with self.lock:
            return list(self.workers)

    def execute(self, worker: str, index: int, job: int) -> int:
        time.sleep(self.delay)
        with self.lock:
            done = sum(1 for w, _ in self.ran if w == worker)
            if self.fail_after.get(worker) == done:
                raise WorkerLost(f"{worker} died at job {index}", details={"partial": index})
            self.ran.append((worker, index))
        return job * job


def test_dispatch__results_in_job_order_and_every_worker_takes_jobs():
    pool = Pool(["a", "b", "c"])
    report: DispatchReport[str] = DispatchReport()
    jobs = list(range(30))
    out = dispatch(jobs, pool.execute, pool.available, no_worker_timeout=5.0, report=report)
    assert out == [j * j for j in jobs]
    assert sorted(i for _, i in pool.ran) == jobs  # each job once
    assert set(report.ran_on.values()) == {"a", "b", "c"}
    assert report.lost == []


def test_dispatch__a_lost_workers_job_runs_again_elsewhere_once():
    pool = Pool(["a", "b"])
    pool.fail_after = {"b": 1}  # b completes one job and dies in its second
    report: DispatchReport[str] = DispatchReport()
    jobs = list(range(10))
    out = dispatch(jobs, pool.execute, pool.available, no_worker_timeout=5.0, report=report)
    assert out == [j * j for j in jobs]
    counts = Counter(i for _, i in pool.ran)
    assert counts == Counter(jobs)  # nothing lost, nothing duplicated
    ((worker, cut, why),) = report.lost
    assert worker == "b" and why == f"b died at job {cut}"
    assert report.ran_on[cut] == "a"  # run again by the other worker
    assert [w for w, _ in pool.ran].count("b") == 1  # b took no job after it was lost


def test_dispatch__a_worker_that_joins_mid_run_takes_the_next_jobs():
    pool = Pool(["a"], delay=0.02)
    jobs = list(range(40))
    report: DispatchReport[str] = DispatchReport()

    def join_later() -> None:
        while len(pool.ran) < 5:
            time.sleep(0.005)
        with pool.lock:
            pool.workers.append("late")

    joiner = threading.Thread(target=join_later)
    joiner.start()
    out = dispatch(jobs, pool.execute, pool.available, no_worker_timeout=5.0, report=report)
    joiner.join()
    assert out == [j * j for j in jobs]
    late = [i for w, i in pool.ran if w == "late"]
    assert late and min(late) >= 5  # from its next job on


def test_dispatch__no_worker_left__raises_naming_the_lost_ones():
    pool = Pool(["a"])
    pool.fail_after = {"a": 0}
    started = time.monotonic()
    with pytest.raises(NoWorkerLeft, match=r"no worker for 0.3 s \(lost: a \(a died at job 0\)\)"):
        dispatch([1, 2], pool.execute, pool.available, no_worker_timeout=0.3)
    assert time.monotonic() - started < 30.0  # it ends, also under load


def test_dispatch__a_fatal_error_is_raised_and_no_job_starts_after_it():
    pool = Pool(["a", "b"], delay=0.02)

    def execute(worker: str, index: int, job: int) -> int:
        if index == 2:
            raise ValueError("bad spec")
        return pool.execute(worker, index, job)

    with pytest.raises(ValueError, match="bad spec"):
        dispatch(list(range(20)), execute, pool.available, no_worker_timeout=5.0)
    assert len(pool.ran) < 20


def test_dispatch__stop_request_ends_it():
    pool = Pool(["a"], delay=0.05)
    stop = threading.Event()
    threading.Timer(0.2, stop.set).start()
    with pytest.raises(DispatchStopped):
        dispatch(
            list(range(100)),
            pool.execute,
            pool.available,
            no_worker_timeout=5.0,
            should_stop=stop.is_set,
        )
    assert len(pool.ran) < 100
