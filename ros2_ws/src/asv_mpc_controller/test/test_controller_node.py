"""Controller node over real DDS with the simulator node (per-test Context and domain)."""

from __future__ import annotations

import math
import threading

import numpy as np
import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common.qos import reliable_qos
from asv_common.repeats import RepeatFilter
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_mpc_controller.theta import THETA, THETA_0
from asv_msgs.msg import PolicySensitivity, ThrusterCommand, VesselState
from asv_sim.simulator_node import SimulatorNode


class Listener(Node):
    """Records commands, sensitivities and states (an exact repeat once, as every consumer
    does; ``repeats`` counts them); publishes states; calls the parameter services."""

    def __init__(self, ctx) -> None:
        super().__init__("listener", context=ctx)
        self.lock = threading.Lock()
        self.repeats = RepeatFilter()
        self.commands: list[ThrusterCommand] = []
        self.sensitivities: list[PolicySensitivity] = []
        self.states: list[VesselState] = []
        qos = reliable_qos(1000)
        self.create_subscription(ThrusterCommand, "thruster_command", self._cmd, qos)
        self.create_subscription(PolicySensitivity, "policy_sensitivity", self._sens, qos)
        self.create_subscription(VesselState, "vessel_state", self._state, qos)
        self.state_pub = self.create_publisher(VesselState, "vessel_state", qos)
        self.set_atomic = self.create_client(
            SetParametersAtomically, "/asv_mpc_controller/set_parameters_atomically"
        )
        self.set_params = self.create_client(SetParameters, "/asv_mpc_controller/set_parameters")

    def _add(self, stream: str, store: list, m) -> None:
        with self.lock:
            if not self.repeats.is_repeat(stream, m.episode, m.step, m):
                store.append(m)

    def _cmd(self, m: ThrusterCommand) -> None:
        self._add("command", self.commands, m)

    def _sens(self, m: PolicySensitivity) -> None:
        self._add("sensitivity", self.sensitivities, m)

    def _state(self, m: VesselState) -> None:
        self._add("state", self.states, m)


def _double_array(name: str, values: list) -> ParameterMsg:
    return ParameterMsg(
        name=name,
        value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=values),
    )


def _call(client, request, wait_until):
    assert wait_until(client.service_is_ready, timeout=10.0)
    future = client.call_async(request)
    assert wait_until(future.done, timeout=10.0)
    return future.result()


def test_lockstep__answers_every_state_with_command_and_sensitivity(
    ros_context, spin, wait_until, tmp_path
):
    cap = 25
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": cap}))
    sim = SimulatorNode(
        context=ros_context, parameter_overrides=[Parameter("scenario_file", value=str(scenario))]
    )
    ctrl = MpcControllerNode(context=ros_context)
    listener = Listener(ros_context)
    spin(sim, ctrl, listener)
    assert wait_until(lambda: sim._state_out.get_subscription_count() >= 2, timeout=10.0)
    assert wait_until(lambda: ctrl._cmd_out.get_subscription_count() >= 2, timeout=10.0)
    assert wait_until(lambda: ctrl._sens_out.get_subscription_count() >= 1, timeout=10.0)
    sim.start_episode(seed=0)
    assert wait_until(lambda: listener.states and listener.states[-1].done, timeout=60.0)
    with listener.lock:
        steps = [m.step for m in listener.commands]
        sens = list(listener.sensitivities)
        states = list(listener.states)
    assert steps == list(range(cap))
    assert [m.step for m in sens] == list(range(cap))
    assert [m.step for m in states] == list(range(cap + 1)) and states[-1].truncated
    for m in sens:
        assert m.solver_status == 0 and m.sensitivity_valid and (m.rows, m.cols) == (14, 5)
        assert m.action_coordinates == "cartesian" and len(m.policy_sensitivity) == 70
        assert np.allclose(m.theta, THETA_0) and m.theta_version == 0
        assert np.array_equal(m.policy_action, m.applied_action)  # no exploration by default
    for c in listener.commands:
        assert all(math.isfinite(v) for v in [*c.force, *c.azimuth]) and c.source == 0
    assert ctrl.stats["answered"] == cap


def test_set_parameters__bad_theta_rejected_good_theta_applied_atomically(
    ros_context, spin, wait_until
):
    ctrl = MpcControllerNode(context=ros_context)
    listener = Listener(ros_context)
    spin(ctrl, listener)
    bad_updates = {
        "wrong length": [_double_array("theta_eta", [1.0, 2.0])],
        "NaN": [_double_array("theta_l", [float("nan"), 0.5])],
        "inf": [_double_array("theta_a", [0.0, float("inf"), 0.0])],
        "out of bounds": [_double_array("theta_d", [-3.0])],
        "upper bound": [_double_array("theta_g", [5.0])],
        "wrong type": [
            ParameterMsg(
                name="theta_g",
                value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="0.5"),
            )
        ],
    }
    for label, params in bad_updates.items():
        res = _call(
            listener.set_atomic, SetParametersAtomically.Request(parameters=params), wait_until
        )
        assert not res.result.successful, label
        assert res.result.reason, label
        assert np.array_equal(ctrl.policy.theta, THETA_0), label
    # several values at once, atomically: a bad one anywhere rejects all
    mixed = [_double_array("theta_g", [0.3]), _double_array("theta_d", [float("nan")])]
    res = _call(listener.set_atomic, SetParametersAtomically.Request(parameters=mixed), wait_until)
    assert not res.result.successful
    assert list(ctrl.get_parameter("theta_g").value) == [0.5]
    good = [_double_array("theta_g", [0.3]), _double_array("theta_d", [20.0])]
    res = _call(listener.set_atomic, SetParametersAtomically.Request(parameters=good), wait_until)
    assert res.result.successful
    # applied at the next solve, with a new version
    state = VesselState(episode=1, step=0)
    state.eta = [0.0, 0.0, math.pi / 4]
    state.nu = [0.4, 0.0, 0.0]
    assert wait_until(lambda: listener.state_pub.get_subscription_count() >= 1, timeout=10.0)
    assert wait_until(lambda: ctrl._sens_out.get_subscription_count() >= 1, timeout=10.0)
    listener.state_pub.publish(state)
    assert wait_until(lambda: len(listener.sensitivities) == 1, timeout=20.0)
    msg = listener.sensitivities[0]
    expected = THETA_0.copy()
    expected[THETA.slices()["theta_g"]] = 0.3
    expected[THETA.slices()["theta_d"]] = 20.0
    assert np.allclose(msg.theta, expected) and msg.theta_version == 1


def test_states__non_finite_and_stale_refused__repeat_answered_again(ros_context, spin, wait_until):
    ctrl = MpcControllerNode(context=ros_context)
    listener = Listener(ros_context)
    spin(ctrl, listener)
    assert wait_until(lambda: listener.state_pub.get_subscription_count() >= 1, timeout=10.0)
    assert wait_until(lambda: ctrl._cmd_out.get_subscription_count() >= 1, timeout=10.0)

    def state(episode: int, step: int, x: float = 0.0) -> VesselState:
        m = VesselState(episode=episode, step=step)
        m.eta = [x, 0.0, math.pi / 4]
        m.nu = [0.4, 0.0, 0.0]
        return m

    listener.state_pub.publish(state(1, 0, x=float("nan")))
    listener.state_pub.publish(state(1, 0))
    assert wait_until(lambda: len(listener.commands) == 1, timeout=20.0)
    # a subscription matched after the answer was published gets the current answer
    late = Node("late", context=ros_context)
    got: list[PolicySensitivity] = []
    late.create_subscription(PolicySensitivity, "policy_sensitivity", got.append, reliable_qos(10))
    spin(late)
    assert wait_until(lambda: len(got) == 1, timeout=10.0)
    assert got[0].step == 0 and ctrl._sens_out.resends["matched"] >= 1
    # the same state again (the simulator did not get the command): the same answer again,
    # not solved anew; the listener counts it as a repeat of the one command
    listener.state_pub.publish(state(1, 0))
    assert wait_until(lambda: listener.repeats.repeats["command"] >= 1, timeout=10.0)
    assert wait_until(lambda: listener.repeats.repeats["sensitivity"] >= 2, timeout=10.0)
    assert ctrl.stats["repeats_answered"] == 1 and ctrl.stats["answered"] == 1
    listener.state_pub.publish(state(1, 1))
    assert wait_until(lambda: len(listener.commands) == 2, timeout=20.0)
    listener.state_pub.publish(state(1, 1, x=0.5))  # another state for an answered step
    assert wait_until(lambda: ctrl.stats["refused_stale_step"] == 1, timeout=5.0)
    assert ctrl.stats["refused_non_finite"] == 1
    assert [c.step for c in listener.commands] == [0, 1]
    # another first state of the current episode id: a restarted simulator's episode
    listener.state_pub.publish(state(1, 0, x=1.0))
    assert wait_until(lambda: len(listener.commands) == 3, timeout=20.0)
    assert ctrl.stats["episode_id_restarts"] == 1 and ctrl.stats["answered"] == 3
