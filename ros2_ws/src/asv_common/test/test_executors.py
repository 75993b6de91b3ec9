"""asv_common.executors: the kind from ASV_EXECUTOR, and the events executor delivering raw
messages and timers with the one-argument callbacks the recorder uses."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String

from asv_common.executors import EXECUTOR_ENV, executor_kind, make_executor


def test_kind__events_by_default_single_on_request_and_a_typo_refused(monkeypatch):
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_kind() == "events"
    monkeypatch.setenv(EXECUTOR_ENV, "single")
    assert executor_kind() == "single"
    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    with pytest.raises(ValueError, match="ASV_EXECUTOR='multi': must be one of events, single"):
        executor_kind()


@pytest.mark.parametrize("kind", ["events", "single"])
def test_executor__raw_messages_and_a_timer(kind, monkeypatch, ros_domain_id):
    monkeypatch.setenv(EXECUTOR_ENV, kind)
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    node = executor = None
    try:
        node = rclpy.create_node("executor_probe", context=context)
        got: list[bytes] = []
        ticks: list[int] = []
        node.create_subscription(String, "probe", got.append, 10, raw=True)
        node.create_timer(0.05, lambda: ticks.append(1))
        publisher = node.create_publisher(String, "probe", 10)
        executor = make_executor(context)
        assert isinstance(executor, SingleThreadedExecutor) == (kind == "single")
        executor.add_node(node)
        deadline = time.monotonic() + 30.0
        while (len(got) < 5 or len(ticks) < 2) and time.monotonic() < deadline:
            publisher.publish(String(data="x"))
            executor.spin_once(timeout_sec=0.05)
        assert len(got) >= 5 and all(isinstance(b, bytes) and b"x" in b for b in got)
        assert len(ticks) >= 2
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
