"""The bring-up executable (``asv_bringup.bring_up``, what the launch file runs) against real
managed nodes -- simulators started with ``autostart: false`` -- over their real lifecycle
services: every one configured then activated; a configure that fails reported with the node
and the reason it logged (read from /rosout), exit status 1, across processes; a lost answer
recovered (``asv_common.lifecycle.LifecycleClient``); the start-up timeout naming what it
waited for. The bring-up runs on a context of its own, as in its own process."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from typing import Any

import pytest
from rclpy.parameter import Parameter
from rclpy.task import Future

from asv_bringup.bring_up import NAME, bring_up, failure_in_output, failure_line, parse_args
from asv_common.lifecycle import LifecycleClient
from asv_sim.simulator_node import SimulatorNode


@pytest.fixture
def own_context(ros_domain_id: int) -> Iterator[Any]:
    """A second fresh context on the test's domain: the bring-up's (the nodes are on
    ``ros_context``)."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def simulator(context: Any, namespace: str = "/", **parameters: Any) -> SimulatorNode:
    """A simulator that waits unconfigured, as the launch file starts it."""
    overrides = [Parameter(name, value=value) for name, value in parameters.items()]
    return SimulatorNode(
        context=context, namespace=namespace, autostart=False, parameter_overrides=overrides
    )


def test_bring_up__configures_then_activates_every_node(ros_context, own_context, spin):
    nodes = [simulator(ros_context, "/worker_0"), simulator(ros_context, "/worker_1")]
    spin(*nodes)
    targets = ["/worker_0/asv_simulator", "/worker_1/asv_simulator"]
    lines: list[str] = []
    assert [n.lifecycle_state for n in nodes] == ["unconfigured"] * 2
    assert bring_up(own_context, targets, timeout=60.0, report_line=lines.append) is None
    assert [n.lifecycle_state for n in nodes] == ["active"] * 2
    assert [line.split(" in ")[0] for line in lines] == [
        f"configured {', '.join(targets)}",
        f"activated {', '.join(targets)}",
    ]


def test_bring_up__process__configure_failure__its_reason_and_exit_1(
    ros_context, spin, wait_until, ros_process, tmp_path
):
    """The reason comes from the node's /rosout line: the bring-up has no other way to it."""
    missing = tmp_path / "missing_scenario.yaml"
    bad, good = simulator(ros_context, scenario_file=str(missing)), simulator(ros_context, "/w1")
    spin(bad, good)
    process = ros_process(
        "-m",
        "asv_bringup.bring_up",
        "--timeout",
        "60",
        "/asv_simulator",
        "/w1/asv_simulator",
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    out, err = process.communicate(timeout=90.0)
    assert process.returncode == 1, (out, err)
    assert bad.configure_error is not None and str(missing) in bad.configure_error
    reason = f"bring-up stopped: /asv_simulator failed to configure: {bad.configure_error}"
    assert failure_line(reason) in err.splitlines(), err
    assert failure_in_output(err.encode()) == reason  # what the launch file reads back
    assert bad.lifecycle_state == "unconfigured"
    # configured (requested with the other), never activated: the failure stopped it first
    assert wait_until(lambda: good.lifecycle_state == "inactive", timeout=20.0)
    assert "activated" not in out


class LosesFirstOutcome(LifecycleClient):
    """Loses the first change_state answer and every transition event before the second
    request: the node gets the request, its outcome never arrives (discovery under load)."""

    made: list[LosesFirstOutcome] = []

    def __init__(self, node: Any, target: str) -> None:
        self.sent = 0
        super().__init__(node, target, recheck=0.5)
        LosesFirstOutcome.made.append(self)

    def _on_event(self, msg: Any) -> None:
        if self.sent > 1:
            super()._on_event(msg)

    def _change_state(self, transition: str) -> Future:
        self.sent += 1
        answer = super()._change_state(transition)
        return Future() if self.sent == 1 else answer  # the first answer: never delivered


@pytest.mark.parametrize("fails", [False, True], ids=["succeeds", "fails"])
def test_bring_up__lost_outcome__recovered_from_the_state(
    ros_context, own_context, spin, tmp_path, fails
):
    scenario = {"scenario_file": str(tmp_path / "none.yaml")} if fails else {}
    node = simulator(ros_context, **scenario)
    spin(node)
    LosesFirstOutcome.made = []
    failure = bring_up(
        own_context, ["/asv_simulator"], 20.0, report_line=lambda line: None,
        client=LosesFirstOutcome,
    )  # fmt: skip
    (client,) = LosesFirstOutcome.made
    if fails:  # get_state said unconfigured: configure again, failed again, now answered
        assert failure is not None and client.sent == 2
        assert failure.reason == (
            f"bring-up stopped: /asv_simulator failed to configure: {node.configure_error}"
        )
        assert node.lifecycle_state == "unconfigured"
    else:  # get_state said inactive: configured; activate (answered) next
        assert failure is None and client.sent == 2
        assert node.lifecycle_state == "active"


def test_bring_up__timeout__names_what_it_waited_for(own_context):
    failure = bring_up(own_context, ["/nobody/asv_simulator"], 1.0, report_line=print)
    assert failure is not None
    assert failure.reason == "startup: still waiting for /nobody/asv_simulator's lifecycle services"


def test_failure_in_output__the_last_failure_line_of_any_output():
    text = (
        b"configured /a in 1.0 s\n[WARN] [1.0] [asv_bring_up]: /a: no outcome of activate\n"
        + failure_line("bring-up stopped: /a failed to activate: boom").encode()
        + b"\n"
    )
    assert failure_in_output(text) == "bring-up stopped: /a failed to activate: boom"
    assert failure_in_output(f"[INFO] [{NAME}]: configured /a\n") is None
    assert parse_args(["/a", "/w/b", "--timeout", "5"]).nodes == ["/a", "/w/b"]
    for bad in (["a"], ["/a", "--timeout", "0"], []):
        with pytest.raises(SystemExit):
            parse_args(bad)
