"""The simulator's standard topics: the builders (ROS-free) against the scenario's geometry,
and the node's odom / paths / markers / diagnostics against the VesselStates it publishes."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from asv_common import frames, names
from asv_common import standard_msgs as sm
from asv_common.lifecycle import LifecycleClient
from asv_common.qos import reliable_qos
from asv_model.scenario import Scenario
from asv_msgs.msg import ThrusterCommand, VesselState
from asv_sim import scene_msgs, transforms
from asv_sim.simulator_node import SimulatorNode
from asv_sim.standard_topics import simulator_diagnostic

STAMP = Time(sec=3)


def test_safe_region_vertices__a_unit_square_in_enu_counter_clockwise_order():
    a = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]  # 0 <= x_n <= 1, 0 <= y_e <= 2
    v = scene_msgs.safe_region_vertices(a, [1.0, 0.0, 2.0, 0.0])
    assert sorted(map(tuple, v.tolist())) == [(0.0, 0.0), (0.0, 2.0), (1.0, 0.0), (1.0, 2.0)]
    enu = frames.ned_to_enu_position(v)
    signed_area = 0.5 * np.sum(
        enu[:, 0] * np.roll(enu[:, 1], -1) - np.roll(enu[:, 0], -1) * enu[:, 1]
    )
    assert signed_area == pytest.approx(2.0)  # positive: counter-clockwise in ENU
    with pytest.raises(ValueError, match="bounded"):
        scene_msgs.safe_region_vertices(a[:2], [1.0, 0.0])


def test_scenario_markers__obstacles_boundaries_region_and_dock(vessel, scenario_config):
    scenario = Scenario(scenario_config, vessel.radius)
    ms = scene_msgs.scenario_markers(scenario, STAMP).markers
    assert ms[0].action == Marker.DELETEALL
    by_ns: dict[str, list[Marker]] = {}
    for m in ms[1:]:
        by_ns.setdefault(m.ns, []).append(m)
    assert {k: len(v) for k, v in by_ns.items()} == {
        "obstacles": 3,
        "collision_boundary": 3,
        "safe_region": 1,
        "dock": 1,
    }
    for m, o in zip(by_ns["collision_boundary"], scenario_config.obstacles, strict=True):
        pts = np.array([(p.x, p.y) for p in m.points])
        centre = frames.ned_to_enu_position(o.center)
        assert np.linalg.norm(pts - centre, axis=1) == pytest.approx(
            np.full(len(pts), o.radius + vessel.radius)
        )
    # every vertex of S is on its boundary: inside (A p <= b) with one row active
    s_pts = [(p.y, p.x) for p in by_ns["safe_region"][0].points]  # back to NED
    for p in s_pts:
        slack = scenario.safe_region_b - scenario.safe_region_a @ np.array(p)
        assert slack.min() == pytest.approx(0.0, abs=1e-6) and slack.min() > -1e-6
    dock = by_ns["dock"][0]
    start = dock.points[0]
    assert (start.x, start.y) == pytest.approx((scenario.dock_pose[1], scenario.dock_pose[0]))


def test_reference_path__from_the_path_start_to_the_dock(vessel, scenario_config):
    scenario = Scenario(scenario_config, vessel.radius)
    path = scene_msgs.reference_path(scenario, STAMP)
    first, last = path.poses[0].pose.position, path.poses[-1].pose.position
    assert (first.x, first.y) == pytest.approx(tuple(scenario_config.path_start[::-1]))
    assert (last.x, last.y) == pytest.approx((scenario.dock_pose[1], scenario.dock_pose[0]))


def test_thruster_markers__a_forward_push_at_heading_north_points_north(vessel):
    eta = [0.0, 0.0, 0.0]  # at the origin, heading north
    force = [0.0, vessel.thrusters[1].f_max, 0.0]
    alpha = [math.pi / 2, 0.0, 0.0]  # thruster 1 pushes straight ahead
    ms = scene_msgs.thruster_markers(vessel, eta, force, alpha, STAMP).markers
    assert [m.ns for m in ms[:2]] == ["hull", "r0"]
    hull = ms[0]  # a box of the vessel's length along the heading: north is ENU yaw pi/2
    assert (hull.type, hull.scale.x) == (Marker.CUBE, vessel.length)
    assert 2.0 * math.atan2(hull.pose.orientation.z, hull.pose.orientation.w) == pytest.approx(
        math.pi / 2
    )
    assert ms[1].scale.x == 2.0 * vessel.radius
    arrow = ms[3]
    tail, head = arrow.points
    assert head.y - tail.y == pytest.approx(scene_msgs.FORCE_ARROW_LENGTH)  # +y = north
    assert head.x - tail.x == pytest.approx(0.0, abs=1e-12)
    t = vessel.thrusters[1]
    assert (tail.x, tail.y) == pytest.approx((t.ly, t.lx))  # FRD (lx, ly) at heading north


def _rotate(q, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q (x, y, z, w)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    u = np.array([x, y, z])
    return 2.0 * u.dot(v) * u + (w * w - u.dot(u)) * v + 2.0 * w * np.cross(u, v)


def test_static_transforms__map_odom_identity__ned_point_lands_at_its_enu_position():
    odom, ned = transforms.static_transforms(STAMP).transforms
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "odom")
    r = odom.transform.rotation
    assert (r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.0, 1.0)
    assert (ned.header.frame_id, ned.child_frame_id) == ("map", "ned")
    q = ned.transform.rotation
    assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0)
    # a point 3 m north, 5 m east, 2 m down (NED) is 5 m east, 3 m north, 2 m below in map
    np.testing.assert_allclose(_rotate(q, np.array([3.0, 5.0, 2.0])), [5.0, 3.0, -2.0])
    # the heading psi (from north, clockwise) is the yaw pi/2 - psi of map
    psi = 0.4
    forward = _rotate(q, np.array([math.cos(psi), math.sin(psi), 0.0]))
    assert math.atan2(forward[1], forward[0]) == pytest.approx(math.pi / 2 - psi)


def test_body_transform__the_enu_pose_of_eta_updated_in_place():
    msg = transforms.body_transform([0.0, 0.0, 0.0], STAMP)
    for eta in ([10.0, -4.0, 0.0], [-2.5, 7.0, math.pi / 2], [1.0, 2.0, -2.0]):
        transforms.set_body_transform(msg, eta, Time(sec=7))
        (t,) = msg.transforms
        assert t.header.stamp == Time(sec=7)
        x, y, yaw = frames.ned_to_enu_pose(eta)
        assert (t.transform.translation.x, t.transform.translation.y) == (x, y)
        q = t.transform.rotation
        assert abs(frames.wrap_angle(2.0 * math.atan2(q.z, q.w) - yaw)) < 1e-12
        # base_link's x axis (forward) points along the heading in map
        forward = _rotate(q, np.array([1.0, 0.0, 0.0]))
        assert forward[:2] == pytest.approx([math.sin(eta[2]), math.cos(eta[2])])


def test_simulator_diagnostic__levels():
    args = ("sim", "", "lockstep", 2, 40, False)
    ok = simulator_diagnostic(*args, False, {"steps": 40}, {"steps": 10})
    assert sm.level_of(ok) == sm.OK and "episode 2 running" in ok.message
    stale = simulator_diagnostic(*args, False, {"stale_step": 3}, {"stale_step": 1})
    assert sm.level_of(stale) == sm.WARN and "stale_step 2" in stale.message
    again = simulator_diagnostic(*args, False, {"stale_step": 3}, {"stale_step": 3})
    assert sm.level_of(again) == sm.OK  # only new rejections warn
    watchdog = simulator_diagnostic(*args, True, {}, {})
    assert sm.level_of(watchdog) == sm.WARN and "watchdog" in watchdog.message


class Viewer(Node):
    """Subscribes to the custom state and every standard topic; answers states with thrust."""

    def __init__(self, ctx) -> None:
        super().__init__("viewer", context=ctx)
        self.lock = threading.Lock()
        self.got: dict[str, list] = {t: [] for t in (*names.STANDARD_TOPICS, "diag", "state")}
        self.cmd = self.create_publisher(ThrusterCommand, names.THRUSTER_COMMAND, reliable_qos(100))
        self.create_subscription(VesselState, names.VESSEL_STATE, self._on_state, reliable_qos(100))
        types = {
            names.ODOMETRY_TYPE: Odometry,
            names.PATH_TYPE: Path,
            names.MARKER_ARRAY_TYPE: MarkerArray,
            names.TF_MESSAGE_TYPE: TFMessage,
        }
        for topic, type_name in names.STANDARD_TOPICS.items():
            latched = topic in names.LATCHED_STANDARD_TOPICS
            self.create_subscription(
                types[type_name],
                topic,
                lambda m, t=topic: self._keep(t, m),
                reliable_qos(1 if latched else 100, latched=latched),
            )
        self.create_subscription(
            DiagnosticArray, names.DIAGNOSTICS, lambda m: self._keep("diag", m), 10
        )

    def _keep(self, topic: str, msg) -> None:
        with self.lock:
            self.got[topic].append(msg)

    def _on_state(self, msg: VesselState) -> None:
        if self.got["state"] and self.got["state"][-1].step == msg.step:
            return  # a resend
        self._keep("state", msg)
        if not msg.done:
            cmd = ThrusterCommand(episode=msg.episode, step=msg.step)
            cmd.force, cmd.azimuth = [0.0, 50.0, 50.0], [math.pi / 2, 0.0, 0.0]
            self.cmd.publish(cmd)


def run_viewed_episode(
    ros_context, spin, wait_until, tmp_path, seed: int, **params
) -> tuple[SimulatorNode, Viewer]:
    """A simulator (step cap 25, ``params``) and a Viewer answering its states, matched both
    ways and with the latched scene received; one episode of ``seed`` run to its done state."""
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("step_cap: 25\n")
    overrides = [Parameter("scenario_file", value=str(scenario))]
    overrides += [Parameter(name, value=value) for name, value in params.items()]
    sim = SimulatorNode(context=ros_context, parameter_overrides=overrides)
    viewer = Viewer(ros_context)
    spin(sim, viewer)
    assert wait_until(
        lambda: (
            viewer.cmd.get_subscription_count() >= 1
            and sim._state_out.get_subscription_count() >= 1
            and viewer.got[names.SCENARIO_MARKERS]
            and viewer.got[names.REFERENCE_PATH]
        ),
        timeout=10.0,
    ), "latched scenario markers and reference path not received"
    sim.start_episode(seed=seed)
    assert wait_until(lambda: viewer.got["state"] and viewer.got["state"][-1].done, timeout=30.0)
    return sim, viewer


def test_node__standard_topics_mirror_the_vessel_states(ros_context, spin, wait_until, tmp_path):
    sim, viewer = run_viewed_episode(
        ros_context,
        spin,
        wait_until,
        tmp_path,
        seed=3,
        travelled_path_every=10,
        view_every=1,
        diagnostics_period=0.2,
    )
    states = viewer.got["state"]
    assert len(states) == 26  # steps 0..25 (truncated at the cap)
    assert wait_until(lambda: len(viewer.got[names.ODOMETRY]) == 26, timeout=5.0)
    assert wait_until(lambda: len(viewer.got[names.THRUSTER_MARKERS]) == 26, timeout=5.0)
    for state, odom in zip(states, viewer.got[names.ODOMETRY], strict=True):
        assert odom.header.stamp == state.header.stamp
        x, y, yaw = frames.ned_to_enu_pose(state.eta)
        assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (x, y)
        q = odom.pose.pose.orientation
        assert abs(frames.wrap_angle(2.0 * math.atan2(q.z, q.w) - yaw)) < 1e-9
        assert odom.twist.twist.linear.y == -state.nu[1]
    # travelled path: at steps 0, 10, 20 and the last one, each the poses so far
    assert wait_until(lambda: len(viewer.got[names.TRAVELLED_PATH]) == 4, timeout=5.0)
    lengths = [len(p.poses) for p in viewer.got[names.TRAVELLED_PATH]]
    assert lengths == [1, 11, 21, 26]
    last = viewer.got[names.TRAVELLED_PATH][-1]
    assert [(p.pose.position.y, p.pose.position.x) for p in last.poses] == [
        tuple(s.eta[:2]) for s in states
    ]
    # /tf: odom -> base_link with every state, at the odometry's pose; /tf_static: the tree
    assert wait_until(lambda: len(viewer.got[names.TF]) == 26, timeout=5.0)
    for odom, tf in zip(viewer.got[names.ODOMETRY], viewer.got[names.TF], strict=True):
        (t,) = tf.transforms
        assert (t.header.frame_id, t.child_frame_id) == (frames.ODOM_FRAME, frames.BODY_FRAME)
        assert t.header.stamp == odom.header.stamp
        assert (t.transform.translation.x, t.transform.translation.y) == (
            odom.pose.pose.position.x,
            odom.pose.pose.position.y,
        )
        assert t.transform.rotation == odom.pose.pose.orientation
    (static,) = viewer.got[names.TF_STATIC]
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [
        ("map", "odom"),
        ("map", "ned"),
    ]
    assert states[0].header.frame_id == "ned"  # VesselState's frame is in the tree
    thr = viewer.got[names.THRUSTER_MARKERS][-1].markers
    assert [m.ns for m in thr] == ["hull", "r0"] + [
        f"thruster/{t.name}" for t in sim.sim.vessel.thrusters
    ]
    assert wait_until(lambda: viewer.got["diag"], timeout=5.0)
    status = viewer.got["diag"][-1].status[0]
    assert status.name == "/asv_simulator: simulator"
    assert sm.level_of(status) == sm.OK
    assert {kv.key: kv.value for kv in status.values}["episode"] == "1"


def test_node__standard_topics_off__none_advertised(ros_context):
    sim = SimulatorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("standard_topics", value=False),
            Parameter("diagnostics_period", value=0.0),
        ],
    )
    try:
        published = {
            name
            for name, _ in sim.get_publisher_names_and_types_by_node(
                sim.get_name(), sim.get_namespace()
            )
        }
        assert not published & {f"/{t}" for t in names.STANDARD_TOPICS}
        assert names.DIAGNOSTICS not in published
        assert "/vessel_state" in published
    finally:
        sim.destroy_node()


def test_node__managed__the_scene_is_published_on_configure_and_withdrawn_on_cleanup(
    ros_context, spin, wait_until
):
    """A managed simulator has no standard topic while unconfigured; configure publishes the
    latched scene (a viewer shows the mission before it is activated); cleanup withdraws it."""
    sim = SimulatorNode(context=ros_context, autostart=False)
    viewer = Viewer(ros_context)
    lifecycle = LifecycleClient(viewer, "/asv_simulator")
    spin(sim, viewer)
    standard = {f"/{t}" for t in names.STANDARD_TOPICS}

    def advertised() -> set[str]:
        found = viewer.get_publisher_names_and_types_by_node("asv_simulator", "/")
        return {name for name, _ in found} & standard

    def change(name: str) -> bool:
        requested = lifecycle.request(name)
        assert wait_until(lambda: lifecycle.result(requested) is not None, timeout=20.0), name
        return bool(lifecycle.result(requested))

    assert wait_until(lifecycle.ready, timeout=10.0)
    assert advertised() == set() and sim._standard is None
    assert change("configure")
    assert wait_until(
        lambda: viewer.got[names.SCENARIO_MARKERS] and viewer.got[names.REFERENCE_PATH],
        timeout=10.0,
    ), "the latched scene was not published on configure"
    assert viewer.got[names.ODOMETRY] == []  # no state before an episode
    assert change("cleanup")
    assert wait_until(lambda: advertised() == set(), timeout=10.0), advertised()


def test_thruster_markers__in_place_update_matches_the_frames_module(vessel):
    rng = np.random.default_rng(5)
    msg = scene_msgs.thruster_markers(vessel, [0, 0, 0], [0] * 3, [0] * 3, STAMP)
    for _ in range(10):
        eta = [*rng.normal(scale=20.0, size=2), rng.uniform(-math.pi, math.pi)]
        force = rng.uniform(0.0, 100.0, size=3)
        alpha = rng.uniform(-math.pi, math.pi, size=3)
        scene_msgs.set_thruster_markers(msg, vessel, eta, force, alpha, STAMP)
        hull = msg.markers[0].pose.position
        q = msg.markers[0].pose.orientation
        _, _, yaw = frames.ned_to_enu_pose(eta)
        assert abs(frames.wrap_angle(2.0 * math.atan2(q.z, q.w) - yaw)) < 1e-9
        assert (hull.x, hull.y) == pytest.approx(frames.ned_to_enu_position(eta[:2]))
        for marker, t, f, a in zip(msg.markers[2:], vessel.thrusters, force, alpha, strict=True):
            scale = scene_msgs.FORCE_ARROW_LENGTH / max(abs(t.f_min), abs(t.f_max))
            tail = np.array([t.lx, t.ly])
            head = tail + scale * f * np.array([math.cos(a), math.sin(a)])
            got = [(p.x, p.y) for p in marker.points]
            assert got[0] == pytest.approx(tuple(frames.body_to_world_enu(eta, tail)))
            assert got[1] == pytest.approx(tuple(frames.body_to_world_enu(eta, head)))


def test_node__view_every__odom_and_thrusters_every_kth_step_and_the_last(
    ros_context, spin, wait_until, tmp_path
):
    sim, viewer = run_viewed_episode(
        ros_context, spin, wait_until, tmp_path, seed=1, view_every=10, diagnostics_period=0.0
    )
    stamps = {(s.header.stamp.sec, s.header.stamp.nanosec): s.step for s in viewer.got["state"]}
    assert wait_until(lambda: len(viewer.got[names.ODOMETRY]) == 4, timeout=5.0)
    steps = [
        stamps[(o.header.stamp.sec, o.header.stamp.nanosec)] for o in viewer.got[names.ODOMETRY]
    ]
    assert steps == [0, 10, 20, 25]  # every 10th state and the episode's last
    assert len(viewer.got[names.THRUSTER_MARKERS]) == 4
    # the travelled path still holds every state
    assert wait_until(lambda: viewer.got[names.TRAVELLED_PATH], timeout=5.0)
    assert wait_until(lambda: len(viewer.got[names.TRAVELLED_PATH][-1].poses) == 26, timeout=5.0)
