"""The simulator as a managed (lifecycle) node, driven over its real lifecycle services
(``asv_simulator/change_state``, ``get_state``, ``transition_event``) from another node."""

from __future__ import annotations

import math
import threading

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common import names
from asv_common import standard_msgs as sm
from asv_common.config_io import ConfigError
from asv_common.lifecycle import TRANSITIONS, LifecycleClient
from asv_common.qos import reliable_qos
from asv_common.repeats import RepeatFilter
from asv_model.vessel import PACKAGE_DIR
from asv_msgs.msg import ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode
from asv_sim.simulator_node import SimulatorNode

VESSEL_DIR = PACKAGE_DIR / "config"

TARGET = "/asv_simulator"
EXPECTED_START = {"configure": "unconfigured", "activate": "inactive", "deactivate": "active"}
CRUISE_F, CRUISE_A = [0.0, 50.0, 50.0], [math.pi / 2, 0.0, 0.0]


class Manager(Node):
    """Drives the simulator's lifecycle; sends commands and resets; records its states (an
    exact repeat once, counted) and its /diagnostics."""

    def __init__(self, ctx) -> None:
        super().__init__("manager", context=ctx)
        self.lifecycle = LifecycleClient(self, TARGET)
        self.lock = threading.Lock()
        self.repeats = RepeatFilter()
        self.states: list[VesselState] = []
        self.diagnostics: list = []
        self.cmd = self.create_publisher(ThrusterCommand, names.THRUSTER_COMMAND, reliable_qos(100))
        self.create_subscription(VesselState, names.VESSEL_STATE, self._on_state, reliable_qos(100))
        self.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, self.diagnostics.append, reliable_qos(10)
        )
        self.reset_client = self.create_client(ResetEpisode, names.RESET_EPISODE)

    def _on_state(self, msg: VesselState) -> None:
        with self.lock:
            if not self.repeats.is_repeat("state", msg.episode, msg.step, msg):
                self.states.append(msg)

    def level(self) -> int | None:
        """The level of the newest /diagnostics status (None before the first)."""
        return sm.level_of(self.diagnostics[-1].status[0]) if self.diagnostics else None

    def steps(self) -> list[int]:
        with self.lock:
            return [m.step for m in self.states]

    def send(self, episode: int, step: int) -> None:
        cmd = ThrusterCommand(episode=episode, step=step)
        cmd.force, cmd.azimuth = CRUISE_F, CRUISE_A
        self.cmd.publish(cmd)


def transition(manager: Manager, wait_until, name: str) -> bool:
    """Request a transition over change_state; its outcome (True: the goal state)."""
    requested = manager.lifecycle.request(name)
    assert wait_until(lambda: manager.lifecycle.result(requested) is not None, timeout=20.0), name
    return bool(manager.lifecycle.result(requested))


def state_of(manager: Manager, wait_until) -> str:
    future = manager.lifecycle.get_state()
    assert wait_until(future.done, timeout=10.0), "no get_state response"
    return future.result().current_state.label


def reset(manager: Manager, wait_until) -> ResetEpisode.Response:
    assert wait_until(manager.reset_client.service_is_ready, timeout=10.0), "no reset service"
    future = manager.reset_client.call_async(ResetEpisode.Request(use_default_initial_state=True))
    assert wait_until(future.done, timeout=10.0), "no reset response"
    return future.result()


def offered(node: Node, service: str) -> bool:
    """The simulator node offers ``service`` (a client's endpoints also show up as a
    service in the graph: ask for the simulator's own)."""
    found = node.get_service_names_and_types_by_node("asv_simulator", "/")
    return service in {name for name, _ in found}


def managed(ctx, spin, wait_until, **params):
    sim = SimulatorNode(
        context=ctx,
        autostart=False,
        parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
    )
    manager = Manager(ctx)
    spin(sim, manager)
    assert wait_until(manager.lifecycle.ready, timeout=10.0), "lifecycle services not offered"
    return sim, manager


def test_lifecycle__unconfigured_inactive_active_inactive_finalized__each_state_does_its_part(
    ros_context, spin, wait_until
):
    sim, manager = managed(ros_context, spin, wait_until, diagnostics_period=0.2)
    # unconfigured: nothing loaded, no reset service, no state topic of its own
    assert state_of(manager, wait_until) == "unconfigured" and sim.sim is None
    assert not offered(manager, "/reset_episode") and sim._state_out is None
    assert wait_until(lambda: manager.diagnostics, timeout=5.0)
    status = manager.diagnostics[-1].status[0]
    assert sm.level_of(status) == sm.OK and status.message == "unconfigured: waiting for configure"

    # configure: loaded, topics and the service offered, but an inactive simulator never steps
    assert transition(manager, wait_until, "configure")
    assert state_of(manager, wait_until) == "inactive" and sim.sim is not None
    refused = reset(manager, wait_until)
    assert not refused.success and "inactive" in refused.message and not sim.sim.started
    assert sim.stats["ignored_inactive"] == 1

    # activate: episodes start and every command steps
    assert transition(manager, wait_until, "activate")
    assert wait_until(
        lambda: (
            sim._state_out.get_subscription_count() >= 1
            and manager.cmd.get_subscription_count() >= 1
        ),
        timeout=10.0,
    )
    started = reset(manager, wait_until)
    assert started.success and started.episode == 1
    assert wait_until(lambda: manager.steps() == [0], timeout=10.0)
    manager.send(1, 0)
    assert wait_until(lambda: manager.steps() == [0, 1], timeout=10.0)

    # deactivate: the command for the current step is ignored and counted, nothing steps
    assert transition(manager, wait_until, "deactivate")
    assert state_of(manager, wait_until) == "inactive"
    manager.send(1, 1)
    assert wait_until(lambda: sim.stats["ignored_inactive"] == 2, timeout=10.0)
    assert sim.sim.state.step == 1 and sim.stats["steps"] == 1 and manager.steps() == [0, 1]
    assert wait_until(lambda: manager.level() == sm.WARN, timeout=5.0), (
        "an inactive simulator that ignores commands is not a WARN"
    )

    # activate again: the paused state is published again at once, and the episode goes on
    assert transition(manager, wait_until, "activate")
    assert wait_until(lambda: sim.state_resends.get("activated", 0) == 1, timeout=5.0)
    assert wait_until(lambda: manager.repeats.repeats["state"] >= 1, timeout=10.0)
    manager.send(1, 1)
    assert wait_until(lambda: manager.steps() == [0, 1, 2], timeout=10.0)

    # deactivate, cleanup: released, the service gone; shutdown: finalized
    assert transition(manager, wait_until, "deactivate")
    assert transition(manager, wait_until, "cleanup")
    assert state_of(manager, wait_until) == "unconfigured" and sim.sim is None
    assert wait_until(lambda: not offered(manager, "/reset_episode"), timeout=10.0)
    assert transition(manager, wait_until, "shutdown")
    assert state_of(manager, wait_until) == "finalized"
    expected = []
    for label in ("configure", "activate", "deactivate", "activate", "deactivate"):
        expected += [(EXPECTED_START[label], TRANSITIONS[label][0]), TRANSITIONS[label]]
    expected += [("inactive", "cleaningup"), ("cleaningup", "unconfigured")]
    expected += [("unconfigured", "shuttingdown"), ("shuttingdown", "finalized")]
    # every transition on transition_event too (what launch's OnStateTransition watches)
    assert wait_until(lambda: len(manager.lifecycle.events) == len(expected), timeout=10.0)
    assert manager.lifecycle.events == expected


def test_lifecycle__configure_failure__reported_with_its_reason_and_configurable_again(
    ros_context, spin, wait_until, tmp_path
):
    scenario = tmp_path / "missing_scenario.yaml"
    sim, manager = managed(
        ros_context, spin, wait_until, scenario_file=str(scenario), diagnostics_period=0.2
    )
    assert not transition(manager, wait_until, "configure")
    assert state_of(manager, wait_until) == "unconfigured" and sim.sim is None
    assert str(scenario) in sim.configure_error and "cannot read" in sim.configure_error
    assert not offered(manager, "/reset_episode")  # what the failed attempt created is gone
    assert sorted(p.topic_name for p in sim.publishers) == [names.DIAGNOSTICS, "/parameter_events"]
    assert wait_until(lambda: manager.level() == sm.ERROR, timeout=5.0)
    assert manager.diagnostics[-1].status[0].message == f"configure failed: {sim.configure_error}"
    scenario.write_text(yaml.safe_dump({"step_cap": 12}))  # fixed: configure again
    assert transition(manager, wait_until, "configure")
    assert sim.configure_error is None and sim.sim.scenario.config.step_cap == 12


@pytest.mark.parametrize("case", ["missing scenario", "vessel not a mapping", "bad vessel field"])
def test_autostart__a_configure_failure_raises_from_the_constructor(ros_context, tmp_path, case):
    """Constructed as before (autostart): the reason raised as ConfigError, as it always was."""
    vessel = tmp_path / "vessel.yaml"
    data = yaml.safe_load((VESSEL_DIR / "vessel_default.yaml").read_text())
    vessel.write_text(
        "- a list\n"
        if case == "vessel not a mapping"
        else yaml.safe_dump({**data, "mass": "heavy"})
    )
    param = (
        Parameter("scenario_file", value=str(tmp_path / "none.yaml"))
        if case == "missing scenario"
        else Parameter("vessel_file", value=str(vessel))
    )
    with pytest.raises(ConfigError) as raised:
        SimulatorNode(context=ros_context, parameter_overrides=[param])
    expected = {"missing scenario": "cannot read", "vessel not a mapping": "mapping"}
    assert expected.get(case, "mass") in str(raised.value)


def test_autostart__parameter_false_waits_unconfigured_and_is_read_only(ros_context):
    sim = SimulatorNode(
        context=ros_context, parameter_overrides=[Parameter("autostart", value=False)]
    )
    try:
        assert sim.lifecycle_state == "unconfigured" and sim.sim is None
        assert sim.describe_parameter("autostart").read_only
        assert not sim.set_parameters([Parameter("autostart", value=True)])[0].successful
    finally:
        sim.destroy_node()
    sim = SimulatorNode(context=ros_context)  # the default: configured and active at once
    try:
        assert sim.lifecycle_state == "active" and sim.get_parameter("autostart").value is True
    finally:
        sim.destroy_node()
