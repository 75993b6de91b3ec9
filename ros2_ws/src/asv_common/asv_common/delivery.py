"""Delivery in the lockstep loop: a message a subscriber missed is published again, unchanged.

The stack's topics are reliable and volatile (``asv_common.qos``): a message reaches exactly the
subscriptions its publisher is matched with when it is published. Matching happens in each
process on its own, after discovery: a subscription that another process already sees in
the graph may not be matched with the publisher yet (under CPU load for a second or more),
and a message published meanwhile never reaches it. In lockstep that would stall an
episode: the simulator waits for the command of a state the controller never got.

A subscription the publisher matches is logged (``<topic>: a subscription matched (N now)``):
whether the *publisher's* side has matched a subscription can be seen only in its own
process, and a message published before that never reaches it, however early the
subscription's side saw the match.

``CurrentPublisher`` keeps the message that is *current* (the state waiting for its command;
the controller's answer to it) and publishes it again, unchanged, when a subscription
matches after it was published (the publisher's ``matched`` event) and when the node asks
(``resend()``: the simulator after ``resend_period`` without a command, the controller when
the state it answered arrives again). Consumers treat these exact repeats as one message
(``asv_common.repeats``).
"""

from __future__ import annotations

import threading
from collections import Counter
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, UnsupportedEventTypeError
from rclpy.node import Node
from rclpy.qos import QoSProfile


class CurrentPublisher:
    """A publisher that publishes its current message again to subscriptions matched late.

    ``publish(msg, current=True)`` publishes and makes ``msg`` the current message (``current``
    False: nothing is current afterwards, e.g. an episode's done state); ``clear()`` ends it;
    ``resend(reason)`` publishes the current message again (False if there is none).
    ``resends`` counts the repeats by reason ("matched" for a late subscription).
    """

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile) -> None:
        self._lock = threading.Lock()
        self._current: Any = None
        self.resends: Counter[str] = Counter()
        self._matches_seen = 0  # subscriptions matched so far (the event's total_count)
        self._logger = node.get_logger()
        events = PublisherEventCallbacks(matched=self._on_matched)
        try:
            self.publisher = node.create_publisher(msg_type, topic, qos, event_callbacks=events)
            self.reports_matches = True
        except UnsupportedEventTypeError:  # this RMW has no matched event: resend() only
            self.publisher = node.create_publisher(msg_type, topic, qos)
            self.reports_matches = False
            node.get_logger().warning(f"{topic}: this RMW reports no matched subscriptions")

    @property
    def current(self) -> Any:
        with self._lock:
            return self._current

    def publish(self, msg: Any, current: bool = True) -> None:
        with self._lock:
            self.publisher.publish(msg)
            self._current = msg if current else None

    def clear(self) -> None:
        with self._lock:
            self._current = None

    def resend(self, reason: str) -> bool:
        """Publish the current message again, unchanged; False if nothing is current."""
        with self._lock:
            if self._current is None:
                return False
            self.publisher.publish(self._current)
            self.resends[reason] += 1
            return True

    def get_subscription_count(self) -> int:
        return self.publisher.get_subscription_count()

    def _on_matched(self, info: Any) -> None:
        # a match since the last event: the cumulative count grew (the events executor can
        # report one with current_count_change 0, the status read after an unreported one)
        with self._lock:
            grew = info.total_count > self._matches_seen
            self._matches_seen = max(self._matches_seen, info.total_count)
        if grew:
            self._logger.info(
                f"{self.publisher.topic_name}: a subscription matched "
                f"({self.publisher.get_subscription_count()} now)"
            )
            self.resend("matched")


__all__ = ["CurrentPublisher"]
