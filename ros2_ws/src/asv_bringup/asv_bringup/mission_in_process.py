"""The mission's nodes in this process on one MultiThreadedExecutor (``--in-process``, for
tests), brought up the same way as the separate processes."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from typing import Any

from asv_bringup.managed import BringUp
from asv_bringup.mission_graph import managed_targets, worker_process_name
from asv_bringup.mission_supervisor import (
    READY,
    Outcome,
    Supervisor,
    bring_up_failed,
    learner_outcome,
    spin_in_thread,
)
from asv_bringup.presets import NODE_BY_ROLE, MissionConfig, start_order
from asv_common.workers import ROOT


class InProcessMission:
    """The nodes in this process, on one MultiThreadedExecutor."""

    def __init__(self, context: Any, mission: MissionConfig | None = None) -> None:
        self.context = context
        self.mission = (mission or MissionConfig(workers=1)).resolved()
        self.namespaces = self.mission.namespaces
        self.nodes_by_name: dict[str, Any] = {}
        self.executor: Any = None
        self.errors: list[BaseException] = []
        self.thread: threading.Thread | None = None

    def nodes(self) -> dict[str, Any]:
        return {name: {"pid": os.getpid(), "in_process": True} for name in self.nodes_by_name}

    def run(self, supervisor: Supervisor, report_line: Callable[[str], None]) -> Outcome:
        from rclpy.executors import MultiThreadedExecutor

        from asv_learner.learner_node import LearnerNode
        from asv_live.bridge_node import FoxgloveBridgeNode
        from asv_mpc_controller.controller_node import MpcControllerNode
        from asv_recording.recorder_node import RecorderNode
        from asv_sim.simulator_node import SimulatorNode

        classes = {
            "recorder": RecorderNode,
            "bridge": FoxgloveBridgeNode,
            "simulator": SimulatorNode,
            "controller": MpcControllerNode,
            "learner": LearnerNode,
        }
        order = start_order(self.mission)
        threads = len(order)  # one per node
        self.executor = MultiThreadedExecutor(num_threads=threads, context=self.context)
        self.executor.add_node(supervisor.monitor)
        learner_spec = NODE_BY_ROLE["learner"]
        for spec, ns in order:  # the learner once the others are up: it starts its worker
            if spec is learner_spec:
                continue
            name = worker_process_name(spec, ns)
            managed = {"autostart": False} if spec.managed else {}
            node = classes[spec.role](context=self.context, namespace=ns, **managed)
            self.nodes_by_name[name] = node
            self.executor.add_node(node)
            report_line(f"created {name}")
        self.thread, self.errors = spin_in_thread(self.executor)
        targets = managed_targets(self.namespaces)

        def reason(target: str, transition: str) -> str | None:
            node = self.nodes_by_name[targets[target]]
            return node.configure_error if transition == "configure" else None

        bring_up = BringUp(supervisor.monitor, targets, reason, report_line)
        since, timeout = time.monotonic(), supervisor.mission.startup_timeout

        def wait_ready() -> Outcome | None:
            if self.errors:
                exc = self.errors[0]
                return Outcome("failed", f"the executor stopped: {type(exc).__name__}: {exc}")
            failure = bring_up.step()
            if failure is not None:
                return bring_up_failed(failure)
            if bring_up.done:
                return READY
            if time.monotonic() - since > timeout:
                waiting = ", ".join(bring_up.waiting_for())
                return Outcome("failed", f"startup: still waiting for {waiting}")
            return None

        try:
            outcome = supervisor.run(wait_ready)
        finally:
            bring_up.close()
        if outcome is not READY:
            return outcome
        learner = classes["learner"](context=self.context, namespace=ROOT)
        self.nodes_by_name[learner_spec.name] = learner
        self.executor.add_node(learner)
        report_line(f"created {learner_spec.name}")

        def check() -> Outcome | None:
            if self.errors:
                exc = self.errors[0]
                return Outcome("failed", f"the executor stopped: {type(exc).__name__}: {exc}")
            if not learner.finished.is_set():
                return None
            return learner_outcome(learner.status.get("phase"), learner.error, learner.exit_code)

        return supervisor.run(check)

    def stop(self) -> None:
        learner = self.nodes_by_name.get(NODE_BY_ROLE["learner"].name)
        if learner is not None:
            learner.stop()
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=10.0)
        if self.thread is not None:
            self.thread.join(timeout=10.0)
        for name in reversed(list(self.nodes_by_name)):  # the recorder last: closes its files
            self.nodes_by_name.pop(name).destroy_node()


__all__ = ["InProcessMission"]
