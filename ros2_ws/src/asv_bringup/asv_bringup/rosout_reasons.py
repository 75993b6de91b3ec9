"""Why a managed node's transition failed, from what it logged on ``/rosout``.

A managed node logs ``configure failed: <reason>`` (``activate failed: ...``) before it
answers the failed transition (``asv_common.lifecycle.ManagedNode``). The runner reads that
line from the node's log file; a process that has no such file -- the bring-up executable
``asv_bringup.bring_up`` under ``ros2 launch`` -- reads the same line from ``/rosout``, where
every node publishes its log (reliable, transient local: the lines a node logged before
this subscription matched are delivered too, for as long as their lifespan, 10 s in rcl).
The reason is taken by the same ``asv_common.lifecycle.failure_in_log`` either way.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable
from typing import Any

from rcl_interfaces.msg import Log

from asv_common.lifecycle import failure_in_log
from asv_common.qos import reliable_qos

ROSOUT = "/rosout"
#: the messages kept per subscription (rcl's rosout publisher keeps as many)
ROSOUT_DEPTH = 1000


def logger_name(node: str) -> str:
    """The logger name of the node with fully qualified name ``node`` (what a ``/rosout``
    message's ``name`` holds): ``/worker_0/asv_simulator`` -> ``worker_0.asv_simulator``."""
    return node.strip("/").replace("/", ".")


class RosoutReasons:
    """The ``/rosout`` lines of the nodes ``targets`` (fully qualified names), on ``node``."""

    def __init__(self, node: Any, targets: Iterable[str]) -> None:
        self.node = node
        self._target_of = {logger_name(t): t for t in targets}
        self._lines: dict[str, list[str]] = {t: [] for t in self._target_of.values()}
        self._lock = threading.Lock()
        self._subscription = node.create_subscription(
            Log, ROSOUT, self._on_log, reliable_qos(ROSOUT_DEPTH, latched=True)
        )

    def _on_log(self, msg: Log) -> None:
        target = self._target_of.get(msg.name)
        if target is not None:
            with self._lock:
                self._lines[target].append(msg.msg)

    def reason(self, target: str, transition: str) -> str | None:
        """The reason of the last ``<transition> failed:`` line ``target`` logged, or None."""
        with self._lock:
            text = "\n".join(self._lines.get(target, []))
        return failure_in_log(text, transition)

    def destroy(self) -> None:
        self.node.destroy_subscription(self._subscription)


__all__ = ["ROSOUT", "RosoutReasons", "logger_name"]
