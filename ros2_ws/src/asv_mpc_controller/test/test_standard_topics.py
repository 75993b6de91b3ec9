"""The controller's standard topics: mpc_horizon against the solve it answers with, the
tightened circles against theta_g, and the diagnostics' levels."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter
from visualization_msgs.msg import MarkerArray

from asv_common import frames, names
from asv_common import standard_msgs as sm
from asv_common.lifecycle import LifecycleClient
from asv_common.qos import reliable_qos
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_mpc_controller.policy import CommandSource, PolicyOutput, SolveStatus
from asv_mpc_controller.standard_topics import controller_diagnostic, tightened_radius
from asv_msgs.msg import PolicySensitivity, VesselState
from asv_sim.simulator_node import SimulatorNode


def _output(status: SolveStatus, source: CommandSource) -> PolicyOutput:
    z = np.zeros(3)
    return PolicyOutput(
        force=z, alpha=z, source=source, policy_action=z, applied_action=z,
        sensitivity=np.zeros((14, 5)), sensitivity_valid=True, status=status,
        solver_message="", iterations=7, solve_time=0.0123, sensitivity_time=0.002,
        theta=np.zeros(14), theta_version=2, solution=None,
    )  # fmt: skip


def test_controller_diagnostic__ok_warn_error():
    ok = controller_diagnostic(
        "c", "", _output(SolveStatus.SUCCESS, CommandSource.MPC), {"solver_failures": 1},
        {"solver_failures": 1},
    )  # fmt: skip
    assert sm.level_of(ok) == sm.OK and "7 iterations, 12.3 ms" in ok.message
    values = {kv.key: kv.value for kv in ok.values}
    assert values["solve_time_ms"] == "12.3" and values["theta_version"] == "2"
    warn = controller_diagnostic(
        "c", "", _output(SolveStatus.SUCCESS, CommandSource.MPC), {"solver_failures": 3},
        {"solver_failures": 1},
    )  # fmt: skip
    assert sm.level_of(warn) == sm.WARN and warn.message.startswith("2 failed solves")
    shifted = _output(SolveStatus.NOT_CONVERGED, CommandSource.SHIFTED_PLAN)
    assert sm.level_of(controller_diagnostic("c", "", shifted, {}, {})) == sm.WARN
    zero = _output(SolveStatus.NAN, CommandSource.ZERO_THRUST)
    err = controller_diagnostic("c", "", zero, {}, {})
    assert sm.level_of(err) == sm.ERROR and "zero thrust" in err.message
    assert sm.level_of(controller_diagnostic("c", "", None, {}, {})) == sm.OK


class Viewer(Node):
    def __init__(self, ctx) -> None:
        super().__init__("viewer", context=ctx)
        self.lock = threading.Lock()
        self.horizons: list[Path] = []
        self.markers: list[MarkerArray] = []
        self.sens: list[PolicySensitivity] = []
        self.states: list[VesselState] = []
        self.diag: list[DiagnosticArray] = []
        q = reliable_qos(1000)
        self.create_subscription(Path, names.MPC_HORIZON, lambda m: self._add(self.horizons, m), q)
        self.create_subscription(
            MarkerArray,
            names.MPC_MARKERS,
            lambda m: self._add(self.markers, m),
            reliable_qos(1, latched=True),
        )
        self.create_subscription(
            PolicySensitivity, names.POLICY_SENSITIVITY, lambda m: self._add(self.sens, m), q
        )
        self.create_subscription(
            VesselState, names.VESSEL_STATE, lambda m: self._add(self.states, m), q
        )
        self.create_subscription(
            DiagnosticArray,
            names.DIAGNOSTICS,
            lambda m: self._add(self.diag, m) if "mpc" in m.status[0].name else None,
            10,
        )
        self.set_atomic = self.create_client(
            SetParametersAtomically, "/asv_mpc_controller/set_parameters_atomically"
        )

    def _add(self, store: list, msg) -> None:
        with self.lock:
            store.append(msg)


def test_node__horizon_follows_each_answer_and_circles_follow_theta_g(
    ros_context, spin, wait_until, tmp_path
):
    cap = 6
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": cap}))
    sim = SimulatorNode(
        context=ros_context, parameter_overrides=[Parameter("scenario_file", value=str(scenario))]
    )
    ctrl = MpcControllerNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("diagnostics_period", value=0.2),
            Parameter("view_every", value=1),
        ],
    )
    viewer = Viewer(ros_context)
    spin(sim, ctrl, viewer)
    assert wait_until(lambda: sim._state_out.get_subscription_count() >= 2, timeout=10.0)
    assert wait_until(lambda: ctrl._sens_out.get_subscription_count() >= 1, timeout=10.0)
    assert wait_until(lambda: viewer.markers, timeout=10.0), "latched mpc_markers not received"
    r0 = tightened_radius(ctrl.policy.scenario, 0.5)
    circle = viewer.markers[-1].markers[1]
    centre = frames.ned_to_enu_position(ctrl.policy.scenario.obstacle_centers[0])
    assert math.dist((circle.points[0].x, circle.points[0].y), centre) == pytest.approx(r0[0])
    scen = ctrl.policy.scenario  # theta_0's theta_g = 0.5: sqrt(1.5) (r_n + r0)
    expected = math.sqrt(1.5) * (scen.obstacle_radii + ctrl.policy.vessel.radius)
    assert r0 == pytest.approx(expected)

    sim.start_episode(seed=0)
    assert wait_until(lambda: viewer.states and viewer.states[-1].done, timeout=60.0)
    assert wait_until(lambda: len(viewer.horizons) == cap, timeout=10.0)
    n = ctrl.policy.config.horizon
    for path, state in zip(viewer.horizons, viewer.states, strict=False):
        assert path.header.stamp == state.header.stamp and len(path.poses) == n + 1
        # the plan starts at the measured state
        first = path.poses[0].pose.position
        assert (first.x, first.y) == pytest.approx(tuple(state.eta[:2][::-1]), abs=1e-6)
    assert wait_until(lambda: viewer.diag, timeout=5.0)
    assert sm.level_of(viewer.diag[-1].status[0]) == sm.OK

    # a new theta_g: the latched circles are published again at the new radius
    request = SetParametersAtomically.Request(
        parameters=[
            ParameterMsg(
                name="theta_g",
                value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[1.0]
                ),
            )
        ]
    )
    assert wait_until(viewer.set_atomic.service_is_ready, timeout=10.0)
    future = viewer.set_atomic.call_async(request)
    assert wait_until(future.done, timeout=10.0) and future.result().result.successful
    before = len(viewer.markers)
    sim.start_episode(seed=1)
    assert wait_until(lambda: len(viewer.markers) > before, timeout=30.0)
    circle = viewer.markers[-1].markers[1]
    radius = tightened_radius(ctrl.policy.scenario, 1.0)[0]
    assert math.dist((circle.points[0].x, circle.points[0].y), centre) == pytest.approx(radius)


def test_node__standard_topics_off(ros_context):
    ctrl = MpcControllerNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("standard_topics", value=False),
            Parameter("diagnostics_period", value=0.0),
        ],
    )
    try:
        published = {
            name
            for name, _ in ctrl.get_publisher_names_and_types_by_node(
                ctrl.get_name(), ctrl.get_namespace()
            )
        }
        assert not published & {f"/{names.MPC_HORIZON}", f"/{names.MPC_MARKERS}", "/diagnostics"}
        assert "/policy_sensitivity" in published
    finally:
        ctrl.destroy_node()


def test_node__managed__markers_on_configure_diagnostics_in_every_state(
    ros_context, spin, wait_until
):
    """A managed controller reports on /diagnostics while unconfigured, publishes its latched
    circles once configured and withdraws its standard topics on cleanup."""
    ctrl = MpcControllerNode(
        context=ros_context,
        autostart=False,
        parameter_overrides=[Parameter("diagnostics_period", value=0.2)],
    )
    viewer = Viewer(ros_context)
    lifecycle = LifecycleClient(viewer, "/asv_mpc_controller")
    spin(ctrl, viewer)
    standard = {f"/{names.MPC_HORIZON}", f"/{names.MPC_MARKERS}"}

    def advertised() -> set[str]:
        found = viewer.get_publisher_names_and_types_by_node("asv_mpc_controller", "/")
        return {name for name, _ in found} & standard

    def change(name: str) -> bool:
        requested = lifecycle.request(name)
        assert wait_until(lambda: lifecycle.result(requested) is not None, timeout=30.0), name
        return bool(lifecycle.result(requested))

    assert wait_until(lifecycle.ready, timeout=10.0)
    assert wait_until(lambda: viewer.diag, timeout=5.0)
    status = viewer.diag[-1].status[0]
    assert status.name == "/asv_mpc_controller: mpc" and sm.level_of(status) == sm.OK
    assert {kv.key: kv.value for kv in status.values}["lifecycle_state"] == "unconfigured"
    assert advertised() == set() and viewer.markers == []
    assert change("configure")
    assert wait_until(lambda: viewer.markers, timeout=10.0), "no latched mpc_markers"
    assert change("cleanup")
    assert wait_until(lambda: advertised() == set(), timeout=10.0), advertised()


def test_horizon_path__empty_without_a_plan():
    from asv_mpc_controller.standard_topics import horizon_path

    assert horizon_path(None, Time()).poses == []
    p = horizon_path(np.array([[1.0, 2.0, 0.0, 0, 0, 0], [3.0, 4.0, 0.0, 0, 0, 0]]), Time())
    assert [(q.pose.position.x, q.pose.position.y) for q in p.poses] == [(2.0, 1.0), (4.0, 3.0)]
