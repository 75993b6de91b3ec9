"""A node's ``/diagnostics`` publisher: every ``period`` wall seconds the node's statuses
(a callable returning diagnostic_msgs/DiagnosticStatus, built with
``asv_common.standard_msgs.diagnostic_status``) in one DiagnosticArray, as the ROS
diagnostics tools (rqt_robot_monitor, diagnostic_aggregator, Foxglove) expect."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from asv_common import names
from asv_common import standard_msgs as sm


class DiagnosticsPublisher:
    def __init__(self, node: Node, period: float, statuses: Callable[[], Sequence[Any]]) -> None:
        if not period > 0.0:
            raise ValueError("period must be > 0")
        self._node, self._statuses = node, statuses
        self._pub = node.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        self.timer = node.create_timer(period, self.publish)

    def publish(self) -> None:
        stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(sm.diagnostic_array(stamp, list(self._statuses())))


def diagnostic_name(node: Node, component: str) -> str:
    """``<fully qualified node name>: <component>`` (unique per worker namespace)."""
    return f"{node.get_fully_qualified_name()}: {component}"


__all__ = ["DiagnosticsPublisher", "diagnostic_name"]
