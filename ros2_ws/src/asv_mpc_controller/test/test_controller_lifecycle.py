"""The MPC controller as a managed (lifecycle) node, driven over its real lifecycle services
(``asv_mpc_controller/change_state``, ``get_state``, ``transition_event``)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common import names
from asv_common import standard_msgs as sm
from asv_common.config_io import ConfigError
from asv_common.lifecycle import LifecycleClient, one_line
from asv_common.qos import reliable_qos
from asv_common.repeats import RepeatFilter
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_mpc_controller.policy import CommandSource
from asv_msgs.msg import PolicySensitivity, ThrusterCommand, VesselState

TARGET = "/asv_mpc_controller"
AZIMUTH = [0.3, -0.2, math.pi / 2]


class Plant(Node):
    """Stands in for the simulator: publishes states; records commands and sensitivities (an
    exact repeat once, counted) and /diagnostics; drives the controller's lifecycle."""

    def __init__(self, ctx) -> None:
        super().__init__("plant", context=ctx)
        self.lifecycle = LifecycleClient(self, TARGET)
        self.lock = threading.Lock()
        self.repeats = RepeatFilter()
        self.commands: list[ThrusterCommand] = []
        self.sensitivities: list[PolicySensitivity] = []
        self.diagnostics: list[DiagnosticArray] = []
        qos = reliable_qos(100)
        self.state_pub = self.create_publisher(VesselState, names.VESSEL_STATE, qos)
        self.create_subscription(ThrusterCommand, names.THRUSTER_COMMAND, self._on_cmd, qos)
        self.create_subscription(
            PolicySensitivity, names.POLICY_SENSITIVITY, self._on_sens, reliable_qos(100)
        )
        self.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, self.diagnostics.append, reliable_qos(10)
        )

    def _on_cmd(self, msg: ThrusterCommand) -> None:
        with self.lock:
            if not self.repeats.is_repeat("command", msg.episode, msg.step, msg):
                self.commands.append(msg)

    def _on_sens(self, msg: PolicySensitivity) -> None:
        with self.lock:
            if not self.repeats.is_repeat("sensitivity", msg.episode, msg.step, msg):
                self.sensitivities.append(msg)

    def command_steps(self) -> list[tuple[int, int]]:
        with self.lock:
            return [(m.step, m.source) for m in self.commands]

    def level(self) -> int | None:
        return sm.level_of(self.diagnostics[-1].status[0]) if self.diagnostics else None

    def publish_state(self, episode: int, step: int) -> VesselState:
        msg = VesselState(episode=episode, step=step)
        msg.header.stamp.sec = 7 + step
        msg.eta, msg.nu = [0.0, 0.0, math.pi / 4], [0.4, 0.0, 0.0]
        msg.applied_force, msg.applied_azimuth = [1.0, 2.0, 3.0], AZIMUTH
        self.state_pub.publish(msg)
        return msg


def transition(plant: Plant, wait_until, name: str) -> bool:
    requested = plant.lifecycle.request(name)
    assert wait_until(lambda: plant.lifecycle.result(requested) is not None, timeout=30.0), name
    return bool(plant.lifecycle.result(requested))


def state_of(plant: Plant, wait_until) -> str:
    future = plant.lifecycle.get_state()
    assert wait_until(future.done, timeout=10.0), "no get_state response"
    return future.result().current_state.label


def managed(ctx, spin, wait_until, **params):
    ctrl = MpcControllerNode(
        context=ctx,
        autostart=False,
        parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
    )
    plant = Plant(ctx)
    spin(ctrl, plant)
    assert wait_until(plant.lifecycle.ready, timeout=10.0), "lifecycle services not offered"
    return ctrl, plant


def matched(ctrl: MpcControllerNode, plant: Plant) -> bool:
    return (
        plant.state_pub.get_subscription_count() >= 1
        and ctrl._cmd_out.get_subscription_count() >= 1
        and ctrl._sens_out.get_subscription_count() >= 1
    )


def test_lifecycle__answers_only_while_active__deactivate_ends_the_current_answer(
    ros_context, spin, wait_until
):
    ctrl, plant = managed(ros_context, spin, wait_until, diagnostics_period=0.2)
    assert state_of(plant, wait_until) == "unconfigured" and ctrl.policy is None
    assert ctrl._cmd_out is None and plant.state_pub.get_subscription_count() == 0

    # configure: the MPC is built and the state subscribed, but an inactive node never answers
    assert transition(plant, wait_until, "configure")
    assert state_of(plant, wait_until) == "inactive" and ctrl.policy is not None
    assert wait_until(lambda: matched(ctrl, plant), timeout=10.0)
    plant.publish_state(1, 0)
    assert wait_until(lambda: ctrl.stats["ignored_inactive"] == 1, timeout=10.0)
    assert ctrl.stats["answered"] == 0 and plant.command_steps() == []

    # activate: every state is answered with a command and a sensitivity
    assert transition(plant, wait_until, "activate")
    plant.publish_state(1, 0)
    assert wait_until(lambda: plant.command_steps() == [(0, CommandSource.MPC)], timeout=30.0)
    assert wait_until(lambda: len(plant.sensitivities) == 1, timeout=10.0)

    # deactivate (lockstep): nothing to zero (the simulator applies nothing without a new
    # command); the answer is no longer current, so the repeated state is not answered
    assert transition(plant, wait_until, "deactivate")
    assert ctrl._cmd_out.current is None and ctrl._sens_out.current is None
    plant.publish_state(1, 0)  # the simulator resends the state it waits on
    assert wait_until(lambda: ctrl.stats["ignored_inactive"] == 2, timeout=10.0)
    assert ctrl.stats["repeats_answered"] == 0 and plant.repeats.repeats["command"] == 0
    assert ctrl.stats["zero_thrust_on_deactivate"] == 0
    assert wait_until(lambda: plant.level() == sm.WARN, timeout=5.0)

    # activate again: answers the next state; cleanup releases the MPC; shutdown finalizes
    assert transition(plant, wait_until, "activate")
    plant.publish_state(1, 1)
    assert wait_until(lambda: [s for s, _ in plant.command_steps()] == [0, 1], timeout=30.0)
    assert ctrl.stats["answered"] == 2
    assert transition(plant, wait_until, "deactivate")
    assert transition(plant, wait_until, "cleanup")
    assert state_of(plant, wait_until) == "unconfigured" and ctrl.policy is None
    assert wait_until(lambda: plant.state_pub.get_subscription_count() == 0, timeout=10.0)
    assert transition(plant, wait_until, "shutdown")
    assert state_of(plant, wait_until) == "finalized"


def test_lifecycle__realtime_deactivate__zero_thrust_for_the_last_answered_step(
    ros_context, spin, wait_until
):
    ctrl, plant = managed(ros_context, spin, wait_until, mode="realtime")
    assert transition(plant, wait_until, "configure")
    assert transition(plant, wait_until, "activate")
    assert wait_until(lambda: matched(ctrl, plant), timeout=10.0)
    state = plant.publish_state(3, 5)
    assert wait_until(lambda: plant.command_steps() == [(5, CommandSource.MPC)], timeout=30.0)
    assert transition(plant, wait_until, "deactivate")
    assert wait_until(lambda: len(plant.commands) == 2, timeout=10.0)
    zero = plant.commands[-1]
    assert (zero.episode, zero.step, zero.source) == (3, 5, CommandSource.ZERO_THRUST)
    assert list(zero.force) == [0.0, 0.0, 0.0]
    assert np.allclose(zero.azimuth, AZIMUTH)  # held where the thrusters point
    assert zero.header.stamp == state.header.stamp
    assert ctrl.stats["zero_thrust_on_deactivate"] == 1
    plant.publish_state(3, 6)  # the realtime simulator goes on stepping: not answered
    assert wait_until(lambda: ctrl.stats["ignored_inactive"] == 1, timeout=10.0)
    assert len(plant.commands) == 2


@pytest.mark.parametrize("case", ["missing MPC file", "theta out of bounds", "bad vessel YAML"])
def test_lifecycle__configure_failure__reported_with_its_reason(
    ros_context, spin, wait_until, tmp_path, case
):
    vessel = tmp_path / "vessel.yaml"
    vessel.write_text("- not a mapping\n")
    params = {
        "missing MPC file": {"mpc_file": str(tmp_path / "mpc.yaml")},
        "theta out of bounds": {"theta_g": [7.0]},
        "bad vessel YAML": {"vessel_file": str(vessel)},
    }[case]
    expected = {
        "missing MPC file": [str(tmp_path / "mpc.yaml"), "cannot read"],
        "theta out of bounds": ["theta"],
        "bad vessel YAML": [str(vessel), "mapping"],
    }[case]
    ctrl, plant = managed(ros_context, spin, wait_until, diagnostics_period=0.2, **params)
    assert not transition(plant, wait_until, "configure")
    assert state_of(plant, wait_until) == "unconfigured" and ctrl.policy is None
    assert all(text in ctrl.configure_error for text in expected), ctrl.configure_error
    assert wait_until(lambda: plant.level() == sm.ERROR, timeout=5.0)
    assert plant.diagnostics[-1].status[0].message == f"configure failed: {ctrl.configure_error}"
    # constructed as before (autostart), the same reason is raised
    with pytest.raises(ConfigError) as raised:
        MpcControllerNode(
            "autostarted",
            context=ros_context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
    assert one_line(str(raised.value)) == ctrl.configure_error
