"""asv_common.delivery.CurrentPublisher: the current message again on a late match, decided by
the matched status's cumulative count (the events executor can report a match with
current_count_change 0)."""

from __future__ import annotations

from types import SimpleNamespace

from rclpy.node import Node
from std_msgs.msg import String

from asv_common.delivery import CurrentPublisher
from asv_common.qos import reliable_qos


def test_matched__resends_once_per_new_match_whatever_current_count_change(ros_context):
    node = Node("delivery_probe", context=ros_context)
    try:
        pub = CurrentPublisher(node, String, "delivery_probe", reliable_qos(10))
        pub.publish(String(data="state 0"))
        # the events executor's report of a first match: change 0, the count already 1
        pub._on_matched(SimpleNamespace(total_count=1, current_count_change=0))
        assert pub.resends["matched"] == 1
        pub._on_matched(SimpleNamespace(total_count=1, current_count_change=0))
        assert pub.resends["matched"] == 1  # the same match again: no repeat
        pub._on_matched(SimpleNamespace(total_count=1, current_count_change=-1))
        assert pub.resends["matched"] == 1  # an unmatch
        pub._on_matched(SimpleNamespace(total_count=2, current_count_change=1))
        assert pub.resends["matched"] == 2  # a new subscription matched
        pub.clear()
        pub._on_matched(SimpleNamespace(total_count=3, current_count_change=1))
        assert pub.resends["matched"] == 2  # nothing current: nothing resent
        pub.publish(String(data="state 1"))  # reached the three matched before it
        pub._on_matched(SimpleNamespace(total_count=3, current_count_change=0))
        assert pub.resends["matched"] == 2  # a match seen before it was published
    finally:
        node.destroy_node()


def test_matched__each_new_match_is_logged_with_the_publishers_count(ros_context):
    """Only the publisher's process sees that its side matched a subscription: it says so, so
    another process can wait for that line (tests/system: the probe before the first state)."""
    node = Node("delivery_log_probe", context=ros_context)
    lines: list[str] = []
    try:
        pub = CurrentPublisher(node, String, "delivery_log_probe", reliable_qos(10))
        pub._logger = SimpleNamespace(info=lines.append)
        sub = node.create_subscription(String, "delivery_log_probe", lambda _: None, 10)
        pub._on_matched(SimpleNamespace(total_count=1, current_count_change=1))
        pub._on_matched(SimpleNamespace(total_count=1, current_count_change=-1))  # an unmatch
        count = pub.get_subscription_count()
        assert lines == [f"/delivery_log_probe: a subscription matched ({count} now)"]
        node.destroy_subscription(sub)
    finally:
        node.destroy_node()
