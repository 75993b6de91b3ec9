"""The mission's nodes as separate OS processes (the runner's default back end): started in
order, the managed ones brought up over their lifecycle services, the learner once the graph is
ready; a worker node that dies while another worker is whole loses that worker only; the bridge
dying after start-up loses only the live view (docs/mission.md)."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from typing import Any

from asv_bringup.managed import BringUp
from asv_bringup.mission_graph import (
    graph_missing,
    managed_targets,
    remote_command,
    worker_process_name,
)
from asv_bringup.mission_supervisor import (
    READY,
    Outcome,
    Supervisor,
    bring_up_failed,
    learner_outcome,
)
from asv_bringup.presets import COMPOSED_WORKER, NODE_BY_ROLE, WORKER_NODES, start_order
from asv_bringup.process_group import ProcessGroup, log_tail, ros_environment
from asv_bringup.resolution import ResolvedConfig
from asv_bringup.run_folder import RunFolder
from asv_common.lifecycle import failure_in_log

BRIDGE = NODE_BY_ROLE["bridge"]


class ProcessMission:
    """The nodes as separate OS processes."""

    def __init__(
        self,
        folder: RunFolder,
        resolved: ResolvedConfig,
        domain_id: int,
        discovery_range: str = "LOCALHOST",
    ) -> None:
        self.folder, self.resolved, self.domain_id = folder, resolved, domain_id
        env = ros_environment(domain_id, folder.ros_logs, os.environ, discovery_range)
        self.group = ProcessGroup(env, folder.logs, resolved.mission.stop_timeout)
        self.namespaces = resolved.mission.local_namespaces  # the workers it starts
        self.remote = resolved.mission.remote_namespaces  # started on other hosts, by hand
        self.lost: dict[str, str] = {}  # worker namespace -> why
        self._worker_of: dict[str, str] = {}  # process name -> its worker's namespace
        self._process_of: dict[str, str] = {}  # a node's process name -> its process's
        self._lost_nodes: set[str] = set()
        self.ready = False  # every node up (the learner started)
        self.live_view_lost: str | None = None  # why the bridge is gone, once it is
        self.report_line: Callable[[str], None] = print

    def nodes(self) -> dict[str, Any]:
        return {
            name: {
                "pid": c.pid,
                "log": str(c.log_path.relative_to(self.folder.path)),
                "exit": c.describe_exit(),
                "cpu_s": None if c.cpu_s is None else round(c.cpu_s, 2),
            }
            for name, c in self.group.children.items()
        }

    def _died(self) -> Outcome | None:
        """A node that exited on its own: a failed run, unless it is a worker's and another
        worker is whole (then the worker is lost: reported, its partner stopped; the learner
        runs its episode again on another worker)."""
        for child in self.group.exited():
            if child.name == NODE_BY_ROLE["learner"].name or child.name in self._lost_nodes:
                continue
            if child.name == BRIDGE.name and self.ready:  # the run goes on without it
                self._lose_live_view(child)
                continue
            namespace = self._worker_of.get(child.name)
            whole = [ns for ns in self.namespaces if ns not in self.lost and self._whole(ns)]
            if namespace is not None and (whole or self.remote):
                self._lose_worker(namespace, child)
                continue
            return Outcome(
                "failed",
                f"{child.name} (pid {child.pid}) died unexpectedly: {child.describe_exit()}",
                [f"last lines of {child.log_path}:", log_tail(child.log_path)],
            )
        return None

    def _lose_live_view(self, child: Any) -> None:
        self._lost_nodes.add(child.name)
        self.live_view_lost = f"{child.name} (pid {child.pid}) died: {child.describe_exit()}"
        self.report_line(f"live view lost: {self.live_view_lost}; the run goes on")
        self.folder.write_status("running", nodes=self.nodes(), live_view_lost=self.live_view_lost)

    def _process(self, name: str) -> str:
        """The process a node runs in (its own, or its worker's when composed)."""
        return self._process_of.get(name, name)

    def _whole(self, namespace: str) -> bool:
        return all(
            self.group.children[self._process(worker_process_name(spec, namespace))].returncode
            is None
            for spec in WORKER_NODES
        )

    def _lose_worker(self, namespace: str, child: Any) -> None:
        reason = f"{child.name} (pid {child.pid}) died: {child.describe_exit()}"
        self.lost[namespace] = reason
        stopped = {child.name}
        for spec in WORKER_NODES:  # the rest of the worker is of no use: stopped by PID
            name = worker_process_name(spec, namespace)
            self._lost_nodes.update((name, self._process(name)))
            if self._process(name) not in stopped:
                self.group.stop(self._process(name))
                stopped.add(self._process(name))
        self.report_line(f"worker {namespace} lost: {reason}; the others go on")
        self.folder.write_status(
            "running",
            nodes=self.nodes(),
            workers_lost=[{"worker": ns, "reason": why} for ns, why in self.lost.items()],
        )

    def run(self, supervisor: Supervisor, report_line: Callable[[str], None]) -> Outcome:
        python, config = sys.executable, self.folder.config
        self.report_line = report_line
        mission = self.resolved.mission
        starts = [
            (spec, worker_process_name(spec, ns), ns)
            for spec, ns in start_order(mission)
            if spec.role != "learner"  # once the others are up
        ]
        if mission.compose_workers:  # one process per worker, at its first node's place
            composed = []
            for spec, name, ns in starts:
                if not spec.per_worker:
                    composed.append((spec, name, ns))
                    continue
                process = worker_process_name(COMPOSED_WORKER, ns)
                self._process_of[name] = process
                if spec is WORKER_NODES[0]:
                    composed.append((COMPOSED_WORKER, process, ns))
            starts = composed
        for spec, name, ns in starts:
            child = self.group.start(name, spec.command(python, config, ns))
            if spec.per_worker:
                self._worker_of[name] = ns
            self.folder.write_status("running", nodes=self.nodes())  # PIDs known at once
            report_line(f"started {name} (pid {child.pid})")
        for ns in self.remote:
            command = remote_command(self.folder, ns, self.domain_id)
            report_line(f"waiting for remote worker {ns}: on its host run {command}")
        ready_since = time.monotonic()
        targets = managed_targets(self.namespaces)
        self.bring_up = BringUp(
            supervisor.monitor,
            targets,
            lambda target, transition: self._failure_reason(
                self._process(targets[target]), transition
            ),
            report_line,
            lambda target: self._log_tail(self._process(targets[target])),
        )

        def wait_ready() -> Outcome | None:
            died = self._died()
            if died is not None:
                return died
            for target, name in targets.items():  # a lost worker's nodes: not waited for
                if name in self._lost_nodes:
                    self.bring_up.drop(target)
            failure = self.bring_up.step()
            if failure is not None:
                return bring_up_failed(failure)
            namespaces = tuple(ns for ns in self.namespaces if ns not in self.lost) + self.remote
            missing = self.bring_up.waiting_for()
            if self.bring_up.done:
                missing = graph_missing(
                    supervisor.monitor, self.resolved, namespaces, live=mission.live
                )
                if not missing:
                    return READY
            if time.monotonic() - ready_since > self.resolved.mission.startup_timeout:
                return Outcome("failed", f"startup: still waiting for {', '.join(missing)}")
            return None

        try:
            outcome = supervisor.run(wait_ready)
        finally:
            self.bring_up.close()
        if outcome is not READY:
            return outcome
        self.ready = True
        learner = NODE_BY_ROLE["learner"]
        report_line(f"nodes ready after {time.monotonic() - ready_since:.1f} s")
        child = self.group.start(learner.name, learner.command(python, config))
        self.folder.write_status("running", nodes=self.nodes())
        report_line(f"started {learner.name} (pid {child.pid})")

        def check() -> Outcome | None:
            died = self._died()
            if died is not None:
                return died
            if child.returncode is None:
                return None
            status = supervisor.monitor.snapshot().status
            out = learner_outcome(status.get("phase"), status.get("error"), child.returncode)
            if out.status != "completed":
                out.details = [f"last lines of {child.log_path}:", log_tail(child.log_path)]
            return out

        return supervisor.run(check)

    def _failure_reason(self, name: str, transition: str) -> str | None:
        """The reason a node's transition failed: its log's ``<transition> failed:`` line
        (logged before the node answers, on unbuffered stderr)."""
        path = self.group.children[name].log_path
        try:
            return failure_in_log(path.read_text(errors="replace"), transition)
        except OSError:
            return None

    def _log_tail(self, name: str) -> list[str]:
        child = self.group.children[name]
        return [f"last lines of {child.log_path}:", log_tail(child.log_path)]

    def stop(self) -> None:
        self.group.stop_all()


__all__ = ["ProcessMission"]
