"""The executor a node process spins on.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python at every wake-up, so each
message costs time in proportion to the node's subscriptions, timers and services (measured,
``benchmarks/executor_overhead.py``: ~0.4 ms per message with 10 subscriptions, ~0.85 ms
with 26). rclpy's ``EventsExecutor`` (C++, ``rclpy.experimental``) dispatches each event
directly: ~0.02 ms whatever the count. The node processes spin on it by default.

``ASV_EXECUTOR=single`` selects the classic executor instead (for an A-B measurement, or if
the experimental one misbehaves on a system). What the events executor of these Jazzy
wheels lacks (measured): its ``spin()`` does not return when a signal shuts the context down
(it spins on at ~60 % of a core and ignores SIGTERM): spin it with
``spin_once(timeout_sec=...)`` in a loop that checks for the stop; it passes no message info
(callbacks take the message only); guard conditions are refused ("Guard conditions not
supported": the live bridge stays on the classic executor); a matched event can come with
``current_count_change`` 0 (compare ``total_count``).
"""

from __future__ import annotations

import os
from typing import Any

EXECUTOR_ENV = "ASV_EXECUTOR"
EXECUTORS = ("events", "single")
DEFAULT_EXECUTOR = "events"


def executor_kind() -> str:
    """The executor chosen by ``ASV_EXECUTOR`` (``events`` when unset)."""
    kind = os.environ.get(EXECUTOR_ENV, "").strip() or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={kind!r}: must be one of {', '.join(EXECUTORS)}")
    return kind


def make_executor(context: Any = None, kind: str | None = None) -> Any:
    """A new executor on ``context``: of ``kind``, or of the chosen kind (see the module)."""
    if kind is not None and kind not in EXECUTORS:
        raise ValueError(f"executor kind {kind!r}: must be one of {', '.join(EXECUTORS)}")
    if (kind or executor_kind()) == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


__all__ = ["DEFAULT_EXECUTOR", "EXECUTORS", "EXECUTOR_ENV", "executor_kind", "make_executor"]
