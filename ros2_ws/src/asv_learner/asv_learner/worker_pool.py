"""The learner's workers: who may run episodes now, who was lost and who came back.

A worker is a simulator + controller pair in a namespace of its own, with a
:class:`~asv_learner.worker_client.WorkerClient` on the learner node. The pool holds them in
adoption order: the configured ones (``workers``), then any other namespace that offers
``reset_service`` (``discover_workers``: a worker started by hand, e.g. on another host), which
is used once the observers (recorder, monitor) of the other workers' topics observe it too, or
after ``startup_timeout``. A worker that dies or stalls mid-episode is marked lost
(:meth:`WorkerPool.lose`); it is used again from the next batch on when its simulator restarted
(a new publisher), when it delivers messages again (its link came back), or when it is back in
the graph after its DDS lease ran out. A permanent loss (another vessel) is never undone.

The pool looks at the graph at most every ``DISCOVERY_PERIOD`` s; its state is guarded by the
node's lock (episodes run on one thread per worker).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from asv_common.workers import find_workers, join_name, split_name
from asv_learner.episode_collector import EpisodeCollector
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_learner.rollout import EpisodeSpec
from asv_learner.worker_client import LearnerError, WorkerClient

DISCOVERY_PERIOD = 0.5  # s between two looks at the graph for workers that joined


def delivered(client: WorkerClient) -> int:
    """States and policy outputs the learner has received from a worker (a lost worker that
    delivers again is reachable again)."""
    counts = client.collector.messages
    return int(counts["states"] + counts["policy_outputs"])


class WorkerPool:
    """The learner node's workers (module docstring). ``configured``: the namespaces the run
    was started with, each one adopted at once."""

    def __init__(
        self,
        node: Node,
        config: LearnerNodeConfig,
        configured: tuple[str, ...],
        stopping: Callable[[], bool],
        group: Any,
        lock: threading.RLock,
    ) -> None:
        self.node, self.config, self.configured = node, config, configured
        self._stopping, self._group, self._lock = stopping, group, lock
        self.workers: dict[str, WorkerClient] = {}  # namespace -> client, in adoption order
        self.lost: dict[str, dict[str, Any]] = {}  # namespace -> why, when, which spec
        self.losses: list[dict[str, Any]] = []  # every loss of the run, also of rejoined ones
        self._lost_gids: dict[str, set[bytes]] = {}
        self._lost_delivered: dict[str, int] = {}  # messages a lost worker had delivered
        self._lost_left: set[str] = set()  # lost workers whose publishers left the graph
        self._candidates: dict[str, float] = {}  # discovered, not yet usable -> first seen
        self._last_discovery = -math.inf
        for ns in configured:
            self.add(ns)

    def add(self, namespace: str) -> WorkerClient:
        client = WorkerClient(self.node, namespace, self.config, self._stopping, self._group)
        with self._lock:
            self.workers[namespace] = client
        return client

    def wait_until_ready(self, deadline: float, check_stop: Callable[[], None]) -> None:
        """Block until every configured worker's controller parameter services and its
        simulator's reset service are ready and each input subscription is matched with a
        publisher (not only seen in the graph); LearnerError naming what is missing at
        ``deadline`` (time.monotonic()). ``check_stop`` raises to abandon the wait."""
        timeout = self.config.startup_timeout
        for ns in self.configured:
            worker = self.workers[ns]
            for client, who in (
                (worker._set_params, f"controller node {worker.controller!r}"),
                (worker._get_params, f"controller node {worker.controller!r}"),
                (worker._reset, "simulator"),
            ):
                while not client.service_is_ready():
                    check_stop()
                    if time.monotonic() > deadline:
                        raise LearnerError(
                            f"service {client.srv_name} not available after {timeout} s: is "
                            f"the {who} running (same ROS_DOMAIN_ID, parameters "
                            "controller_node and workers)?"
                        )
                    time.sleep(0.05)
            for sub in worker.inputs:
                while sub.get_publisher_count() < 1:
                    check_stop()
                    if time.monotonic() > deadline:
                        raise LearnerError(
                            f"no publisher of {sub.topic_name} matched after {timeout} s"
                        )
                    time.sleep(0.05)

    @property
    def collector(self) -> EpisodeCollector:
        """The first configured worker's collector (the only one of a W = 1 run)."""
        return self.workers[self.configured[0]].collector

    @property
    def counters(self) -> dict[str, int]:
        """The collectors' counts (gaps, duplicates, ..., messages) summed over the workers."""
        total: dict[str, int] = {}
        with self._lock:
            workers = list(self.workers.values())
        for w in workers:
            for key, value in w.collector.counters.items():
                total[key] = total.get(key, 0) + value
        return total

    def summary(self) -> dict[str, dict[str, Any]]:
        """Per worker: episodes used, their steps and wall time (per step), lost or not."""
        with self._lock:
            workers = dict(self.workers)
        return {
            ns: {
                "episodes": w.episodes_run,
                "steps": w.steps_run,
                "busy_s": round(w.busy_time, 3),
                "s_per_step": w.busy_time / w.steps_run if w.steps_run else None,
                "lost": ns in self.lost,
            }
            for ns, w in workers.items()
        }

    def usable(self) -> list[str]:
        """The workers episodes may go to now (discovering new ones first)."""
        self.discover()
        with self._lock:
            unusable = {*self.lost, *self._candidates}
            return [ns for ns in self.workers if ns not in unusable]

    def discover(self) -> None:
        """Adopt workers that joined (``discover_workers``) and lost ones that came back."""
        now = time.monotonic()
        if now - self._last_discovery < DISCOVERY_PERIOD:
            return
        self._last_discovery = now
        log = self.node.get_logger()
        with self._lock:
            for ns, gids in list(self._lost_gids.items()):
                why = self._back(ns, gids)
                if why is None:
                    continue
                self._lost_left.discard(ns)
                log.info(f"worker {ns} {why}: using it from the next batch on")
                del self._lost_gids[ns]
                self._lost_delivered.pop(ns, None)
                entry = self.lost.pop(ns, None)
                if entry is not None:
                    entry["rejoined"] = why
            if not self.config.discover_workers:
                return
            names = self.node.get_service_names_and_types()
            for ns in find_workers(names, self.config.reset_service):
                if ns in self.workers and ns not in self._candidates:
                    continue
                client = self.workers.get(ns) or self.add(ns)
                first = self._candidates.setdefault(ns, now)
                missing = client.missing() + self._unobserved(client)
                waited = now - first
                if missing and waited < self.config.startup_timeout:
                    continue
                if missing:
                    log.warning(
                        f"worker {ns}: still missing {missing} after {waited:.0f} s; using it"
                    )
                del self._candidates[ns]
                log.info(f"worker {ns} joined: used from its next episode on")

    def _back(self, ns: str, gids: set[bytes]) -> str | None:
        """Why the lost worker ``ns`` is reachable again, or None."""
        client = self.workers[ns]
        if client.missing():
            return None
        now_gids = client.state_publisher_gids()
        if not now_gids:  # gone from the graph (its DDS lease ran out): may come back
            self._lost_left.add(ns)
            return None
        recovering = ns in self._lost_delivered
        if now_gids - gids:
            return "restarted (a new simulator)"
        if recovering and delivered(client) > self._lost_delivered[ns]:
            return "delivers messages again (its link or its processes came back)"
        if recovering and ns in self._lost_left:
            return "is back in the graph (its link came back after its DDS lease ran out)"
        return None

    def _unobserved(self, client: WorkerClient) -> list[str]:
        """Observers of another worker's topics (recorder, monitor: every subscriber but that
        worker's own controller) that do not subscribe to ``client``'s yet: a joining worker
        is used once what records the others records it too (or after startup_timeout)."""
        others = [w for ns, w in self.workers.items() if ns not in self.lost]
        reference = next((w for w in others if w is not client), None)
        if reference is None:
            return []
        controller = split_name(reference.controller, self.config.controller_node.strip("/"))
        missing = []
        for mine, theirs in (
            (client.state_topic, reference.state_topic),
            (client.sensitivity_topic, reference.sensitivity_topic),
        ):
            infos = self.node.get_subscriptions_info_by_topic(theirs)
            observers = {(i.node_namespace, i.node_name) for i in infos} - {controller}
            infos = self.node.get_subscriptions_info_by_topic(mine)
            have = {(i.node_namespace, i.node_name) for i in infos}
            missing += [f"{join_name(ns, name)} on {mine}" for ns, name in observers - have]
        return missing

    def lose(
        self,
        namespace: str,
        reason: str,
        spec: EpisodeSpec | None,
        update: int,
        permanent: bool = False,
    ) -> None:
        """Mark a worker lost in update ``update``. Unless ``permanent`` (another vessel), it
        is used again once it delivers messages again or its simulator restarted."""
        client = self.workers[namespace]
        with self._lock:
            entry = {
                "worker": namespace,
                "reason": reason,
                "update": update,
                "spec": None if spec is None else spec.tag,
                "episodes_run": client.episodes_run,
                "rejoined": None,
            }
            self.lost[namespace] = entry
            self.losses.append(entry)
            self._lost_gids[namespace] = client.state_publisher_gids()
            if not permanent:
                self._lost_delivered[namespace] = delivered(client)
        self.node.get_logger().warning(
            f"worker {namespace} lost ({reason})"
            + ("" if spec is None else f": {spec.tag} runs again on another worker")
        )


__all__ = ["DISCOVERY_PERIOD", "WorkerPool", "delivered"]
