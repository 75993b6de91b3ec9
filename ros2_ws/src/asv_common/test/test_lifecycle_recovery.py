"""``asv_common.lifecycle.LifecycleClient``: a transition's outcome is found even when the
node's change_state response and its transition event are both lost (what discovery under
load does: the node has not matched this side's readers yet), or the request itself is lost:
after ``recheck`` s the client asks get_state and, at the transition's start state, requests
it again. Real lifecycle nodes over real services; the loss is made by the client."""

from __future__ import annotations

import pytest
from rclpy.node import Node
from rclpy.task import Future

from asv_common.config_io import ConfigError
from asv_common.lifecycle import (
    LifecycleClient,
    ManagedNode,
    declare_autostart,
    outcome_from_state,
)

TARGET = "/recovery_target"


def test_outcome_from_state__goal_start_and_in_between():
    assert outcome_from_state("configure", "inactive") is True
    assert outcome_from_state("configure", "unconfigured") == "again"
    assert outcome_from_state("configure", "configuring") is None
    assert outcome_from_state("activate", "active") is True
    assert outcome_from_state("activate", "inactive") == "again"
    assert outcome_from_state("activate", "unconfigured") is None  # cannot be judged from it
    assert outcome_from_state("shutdown", "active") is None  # several starts: never again


class Target(ManagedNode):
    """A managed node whose configure fails while ``fail`` is set; counts its configures."""

    def __init__(self, context, fail: bool) -> None:
        super().__init__(TARGET.lstrip("/"), context=context)
        self.fail, self.configures = fail, 0
        self._start(declare_autostart(self, False))

    def _configure(self) -> None:
        self.configures += 1
        if self.fail:
            raise ConfigError("vessel.yaml: missing required field(s) ['radius']")


class LossyClient(LifecycleClient):
    """Loses the first request's outcome (its response and every event until the next
    request); ``first``: "answered" (the node gets it), "lost" (the request itself is lost) or
    "delayed" (it reaches the node only just before the next request: that one is refused)."""

    def __init__(self, node: Node, first: str = "answered") -> None:
        self.requests, self.first = 0, first
        super().__init__(node, TARGET, recheck=0.5)

    def _on_event(self, msg) -> None:
        if self.requests != 1 and self.first != "delayed":  # delayed: every event lost too
            super()._on_event(msg)

    def _change_state(self, transition: str) -> Future:
        self.requests += 1
        if self.requests > 1:
            if self.first == "delayed":  # the first arrives now, just before this one
                super()._change_state(transition)
            return super()._change_state(transition)
        if self.first == "answered":
            super()._change_state(transition)  # the node gets it; its answer is dropped
        return Future()  # never completes: the response is lost


@pytest.mark.parametrize(
    ("fail", "first", "expected", "configures"),
    [
        (True, "answered", False, 2),  # failed at once, outcome lost: asked again, fails again
        (False, "answered", True, 1),  # succeeded, outcome lost: get_state says inactive
        (False, "lost", True, 1),  # the request lost: get_state says unconfigured, asked again
        (False, "delayed", True, 1),  # the repeat refused (already inactive): the state decides
        (True, "delayed", False, 2),  # both fail: the state (unconfigured) confirms it
    ],
    ids=[
        "failed-outcome-lost",
        "succeeded-outcome-lost",
        "request-lost",
        "delayed",
        "delayed-fail",
    ],
)
def test_lifecycle_client__lost_outcome__found_from_the_state(
    ros_context, spin, wait_until, fail, first, expected, configures
):
    target = Target(ros_context, fail)
    manager = Node("recovery_manager", context=ros_context)
    client = LossyClient(manager, first)
    try:
        spin(target, manager)
        assert wait_until(client.ready, timeout=20.0)
        requested = client.request("configure")
        assert wait_until(lambda: client.result(requested) is not None, timeout=20.0)
        assert client.result(requested) is expected
        assert target.configures == configures
        assert requested.attempts == (1 if first == "answered" and not fail else 2)
        assert target.lifecycle_state == ("inactive" if expected else "unconfigured")
    finally:
        client.destroy()
        manager.destroy_node()
        target.destroy_node()
