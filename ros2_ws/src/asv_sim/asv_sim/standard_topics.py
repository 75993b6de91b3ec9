"""The simulator node's standard topics (docs/live-view.md): the thin wiring of
``asv_sim.scene_msgs`` and ``asv_common.standard_msgs`` to publishers.

- ``odom`` (nav_msgs/Odometry) and ``thruster_markers`` every ``view_every`` steps and with
  an episode's first and last state (the node passes 1 in realtime mode: every state);
- ``travelled_path`` (nav_msgs/Path) of the episode so far, every ``travelled_path_every``
  steps and with the episode's last state;
- ``reference_path`` and ``scenario_markers``, latched, once at start;
- with ``tf``: ``tf`` (odom -> base_link) with every state and ``tf_static`` (map -> odom,
  map -> ned), latched, once at start (``asv_sim.transforms``).

QoS: reliable, keep-last 10 (a viewer that lags loses old poses; the lockstep loop never
waits for it: these publishers are not the stack's control path). Diagnostics:
``simulator_diagnostic`` (levels: OK; WARN while the watchdog holds zero thrust or when
commands were rejected since the last report).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from asv_common import names
from asv_common import standard_msgs as sm
from asv_common.qos import reliable_qos
from asv_model.scenario import Scenario
from asv_model.vessel import VesselConfig
from asv_sim import scene_msgs, transforms

DEPTH = 10
TF_DEPTH = 100  # what tf2_ros's broadcaster offers on /tf


class SimulatorStandardTopics:
    """Publishes the standard mirror of each VesselState (``on_state``)."""

    def __init__(
        self,
        node: Node,
        scenario: Scenario,
        vessel: VesselConfig,
        travelled_path_every: int,
        view_every: int = 1,
        tf: bool = True,
    ) -> None:
        self._vessel = vessel
        self._every = travelled_path_every
        self._view_every = view_every
        qos, latched = reliable_qos(DEPTH), reliable_qos(1, latched=True)
        self._odom = node.create_publisher(Odometry, names.ODOMETRY, qos)
        self._travelled = node.create_publisher(Path, names.TRAVELLED_PATH, qos)
        self._thrusters = node.create_publisher(MarkerArray, names.THRUSTER_MARKERS, qos)
        reference = node.create_publisher(Path, names.REFERENCE_PATH, latched)
        markers = node.create_publisher(MarkerArray, names.SCENARIO_MARKERS, latched)
        stamp = node.get_clock().now().to_msg()
        reference.publish(scene_msgs.reference_path(scenario, stamp))
        markers.publish(scene_msgs.scenario_markers(scenario, stamp))
        self._tf: Any = None
        if tf:
            self._tf = node.create_publisher(TFMessage, names.TF, reliable_qos(TF_DEPTH))
            static = node.create_publisher(TFMessage, names.TF_STATIC, latched)
            static.publish(transforms.static_transforms(stamp))
            self._tf_msg = transforms.body_transform([0.0, 0.0, 0.0], stamp)
        self._path: Path | None = None
        self._episode: int | None = None
        # the per-step messages, built once and updated in place (publish copies them out)
        self._odom_msg = sm.odometry([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], stamp)
        zeros = [0.0] * vessel.n_thrusters
        self._thruster_msg = scene_msgs.thruster_markers(vessel, [0, 0, 0], zeros, zeros, stamp)

    def on_state(self, msg: Any) -> None:
        """A new VesselState (not a repeat) was published."""
        stamp = msg.header.stamp
        if self._tf is not None:
            transforms.set_body_transform(self._tf_msg, msg.eta, stamp)
            self._tf.publish(self._tf_msg)
        if self._path is None or msg.episode != self._episode or msg.step == 0:
            self._path, self._episode = sm.path([], stamp), msg.episode
        self._path.poses.append(sm.pose_stamped(np.asarray(msg.eta), stamp))
        self._path.header.stamp = stamp
        if msg.done or msg.step % self._every == 0:
            self._travelled.publish(self._path)
        if not (msg.done or msg.step % self._view_every == 0):
            return
        sm.set_odometry(self._odom_msg, msg.eta, msg.nu, stamp)
        self._odom.publish(self._odom_msg)
        scene_msgs.set_thruster_markers(
            self._thruster_msg,
            self._vessel,
            msg.eta,
            msg.applied_force,
            msg.applied_azimuth,
            stamp,
        )
        self._thrusters.publish(self._thruster_msg)


def simulator_diagnostic(
    name: str,
    hardware_id: str,
    mode: str,
    episode: int,
    step: int,
    done: bool,
    watchdog: bool,
    counts: dict[str, int],
    counts_before: dict[str, int],
) -> Any:
    """The simulator's DiagnosticStatus from its state and its counters (now and at the last
    report): WARN while the watchdog is active or if commands were rejected since."""
    rejected = {
        k: counts.get(k, 0) - counts_before.get(k, 0)
        for k in ("wrong_episode", "future_step", "stale_step", "non_finite")
    }
    new_rejections = {k: n for k, n in rejected.items() if n > 0}
    if watchdog:
        level, message = sm.WARN, "watchdog: no fresh command, zero thrust"
    elif new_rejections:
        level = sm.WARN
        message = "commands rejected: " + ", ".join(f"{k} {n}" for k, n in new_rejections.items())
    elif episode == 0:
        level, message = sm.OK, "waiting for the first episode"
    else:
        level, message = sm.OK, f"episode {episode} {'done' if done else 'running'}, step {step}"
    values = {"mode": mode, "episode": episode, "step": step, "done": done, **counts}
    return sm.diagnostic_status(name, level, message, values, hardware_id)


__all__ = ["SimulatorStandardTopics", "simulator_diagnostic"]
