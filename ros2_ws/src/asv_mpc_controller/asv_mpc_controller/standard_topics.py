"""The controller node's standard topics (docs/standard-topics.md): builders (ROS-free) and
their thin wiring to publishers.

- ``mpc_horizon`` (nav_msgs/Path): the positions the last solve predicts, eta_0 .. eta_N,
  with every ``view_every``-th answer (the node passes 1 in realtime mode); empty when the
  solve failed (there is no valid plan to show);
- ``mpc_markers`` (MarkerArray, latched): the tightened obstacle circles the plan keeps,
  sqrt(1 + theta_g) (r_n + r0) (eq. mpc_4), again whenever theta changes;
- ``/diagnostics``: ``controller_diagnostic``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Path
from numpy.typing import ArrayLike
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from asv_common import names
from asv_common import standard_msgs as sm
from asv_common.qos import reliable_qos
from asv_model.scenario import Scenario
from asv_mpc_controller.policy import CommandSource, PolicyOutput, SolveStatus
from asv_mpc_controller.theta import THETA

TIGHTENED = (0.95, 0.75, 0.1, 1.0)
DEPTH = 10


def tightened_radius(scenario: Scenario, theta_g: float) -> np.ndarray:
    """sqrt(1 + theta_g) (r_n + r0): where g_n + theta_g <= 0 puts the plan's boundary."""
    return math.sqrt(1.0 + float(theta_g)) * (scenario.obstacle_radii + scenario.vessel_radius)


def tightened_markers(scenario: Scenario, theta_g: float, stamp: Time) -> MarkerArray:
    markers = [sm.delete_all_marker(stamp)]
    for n, (centre, radius) in enumerate(
        zip(scenario.obstacle_centers, tightened_radius(scenario, theta_g), strict=True)
    ):
        markers.append(sm.circle_marker("tightened", n, centre, radius, stamp, TIGHTENED))
    return MarkerArray(markers=markers)


def horizon_path(predicted_states: ArrayLike | None, stamp: Time) -> Path:
    """The predicted poses (rows [eta, nu]); no poses without a plan."""
    if predicted_states is None:
        return sm.path([], stamp)
    return sm.path(np.asarray(predicted_states, dtype=float)[:, :3], stamp)


def controller_diagnostic(
    name: str,
    hardware_id: str,
    last: PolicyOutput | None,
    counts: dict[str, int],
    counts_before: dict[str, int],
) -> Any:
    """ERROR when the last command was zero thrust (no plan left), WARN when solves failed
    since the last report (the shifted plan stood in), OK otherwise."""
    failures = counts.get("solver_failures", 0) - counts_before.get("solver_failures", 0)
    values: dict[str, Any] = dict(counts)
    if last is None:
        return sm.diagnostic_status(name, sm.OK, "waiting for a state", values, hardware_id)
    values.update(
        status=last.status.name,
        command_source=last.source.name,
        iterations=last.iterations,
        solve_time_ms=1e3 * last.solve_time,
        sensitivity_time_ms=1e3 * last.sensitivity_time,
        theta_version=last.theta_version,
    )
    if last.source == CommandSource.ZERO_THRUST:
        level, message = sm.ERROR, f"solver {last.status.name}: zero thrust, no plan left"
    elif failures > 0 or last.status != SolveStatus.SUCCESS:
        level = sm.WARN
        message = f"{failures} failed solves since the last report (last {last.status.name})"
    else:
        level = sm.OK
        message = f"solved in {last.iterations} iterations, {1e3 * last.solve_time:.1f} ms"
    return sm.diagnostic_status(name, level, message, values, hardware_id)


class ControllerStandardTopics:
    def __init__(self, node: Node, scenario: Scenario, view_every: int = 1) -> None:
        self._scenario = scenario
        self._view_every = view_every
        self._clock = node.get_clock()
        self._horizon = node.create_publisher(Path, names.MPC_HORIZON, reliable_qos(DEPTH))
        self._markers = node.create_publisher(
            MarkerArray, names.MPC_MARKERS, reliable_qos(1, latched=True)
        )
        self._theta_g: float | None = None
        self._plan: Path | None = None

    def on_theta(self, theta: ArrayLike) -> None:
        """Publish the tightened circles when theta_g differs from the last one shown."""
        theta_g = float(np.asarray(theta, dtype=float)[THETA.slices()["theta_g"]][0])
        if theta_g != self._theta_g:
            self._theta_g = theta_g
            stamp = self._clock.now().to_msg()
            self._markers.publish(tightened_markers(self._scenario, theta_g, stamp))

    def wants(self, step: int) -> bool:
        """Whether the answer to ``step`` is shown (every ``view_every``-th step)."""
        return step % self._view_every == 0

    def on_answer(self, stamp: Time, predicted_states: ArrayLike | None) -> None:
        """The horizon of this answer: the poses updated in place (new ones cost ~2 ms)."""
        if predicted_states is None:
            self._horizon.publish(horizon_path(None, stamp))
            return
        etas = np.asarray(predicted_states, dtype=float)[:, :3]
        if self._plan is None or len(self._plan.poses) != len(etas):
            self._plan = horizon_path(etas, stamp)
        else:
            self._plan.header.stamp = stamp  # one header, shared by its poses
            for pose, eta in zip(self._plan.poses, etas, strict=True):
                sm.set_pose(pose.pose, eta)
        self._horizon.publish(self._plan)


__all__ = [
    "ControllerStandardTopics",
    "controller_diagnostic",
    "horizon_path",
    "tightened_markers",
    "tightened_radius",
]
