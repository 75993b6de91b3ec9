"""System-test fixtures: a probe node that watches the stack's topics and drives resets."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import pytest
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from asv_msgs.msg import PolicySensitivity, ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode


def reliable(depth: int = 1000) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE
    )


class Probe(Node):
    """Records every VesselState, ThrusterCommand and PolicySensitivity; calls reset_episode."""

    def __init__(self, context: Any) -> None:
        super().__init__("system_probe", context=context)
        self.lock = threading.Lock()
        self.states: list[VesselState] = []
        self.commands: list[ThrusterCommand] = []
        self.sensitivities: list[PolicySensitivity] = []
        self.create_subscription(VesselState, "vessel_state", self._add(self.states), reliable())
        self.create_subscription(
            ThrusterCommand, "thruster_command", self._add(self.commands), reliable()
        )
        self.create_subscription(
            PolicySensitivity, "policy_sensitivity", self._add(self.sensitivities), reliable()
        )
        self.reset_client = self.create_client(ResetEpisode, "reset_episode")

    def _add(self, store: list) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with self.lock:
                store.append(msg)

        return callback

    def snapshot(self) -> tuple[list, list, list]:
        with self.lock:
            return list(self.states), list(self.commands), list(self.sensitivities)

    def reset(self, wait_until: Callable[..., bool], seed: int = 0, attempts: int = 5) -> Any:
        """reset_episode with retries (a cross-process response can be lost under load)."""
        assert wait_until(self.reset_client.service_is_ready, timeout=30.0), "no reset_episode"
        request = ResetEpisode.Request(use_default_initial_state=True, seed=seed)
        for _ in range(attempts):
            future = self.reset_client.call_async(request)
            if wait_until(future.done, timeout=5.0):
                return future.result()
            self.reset_client.remove_pending_request(future)
        raise AssertionError("no reset_episode response")

    def episode_states(self, episode: int) -> list[VesselState]:
        return [m for m in self.snapshot()[0] if m.episode == episode]


def steps_of(messages: list, episode: int) -> list[int]:
    return [m.step for m in messages if m.episode == episode]


@pytest.fixture
def probe(ros_context: Any, spin: Callable[..., Any]) -> Probe:
    """A spinning Probe on the test's context (destroyed by the spin fixture)."""
    node = Probe(ros_context)
    spin(node)
    return node


@pytest.fixture
def steps() -> Callable[[list, int], list[int]]:
    return steps_of
