"""asv_common.standard_msgs: each standard message against hand-computed content."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from asv_common import standard_msgs as sm

STAMP = Time(sec=12, nanosec=500_000_000)


def test_odometry__heading_north_at_10n_3e_moving_ahead_and_to_starboard():
    msg = sm.odometry([10.0, 3.0, 0.0], [2.0, 0.5, 0.1], STAMP)
    assert (msg.header.frame_id, msg.child_frame_id) == ("map", "base_link")
    assert msg.header.stamp == STAMP
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    assert (p.x, p.y, p.z) == (3.0, 10.0, 0.0)  # east, north, up
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))
    t = msg.twist.twist
    assert (t.linear.x, t.linear.y, t.angular.z) == (2.0, -0.5, -0.1)  # FLU: left, CCW


def test_path__poses_in_order_and_stamped():
    msg = sm.path([[0.0, 0.0, math.pi / 2], [1.0, 2.0, math.pi / 2]], STAMP)
    assert msg.header.frame_id == "map"
    assert [(ps.pose.position.x, ps.pose.position.y) for ps in msg.poses] == [
        (0.0, 0.0),
        (2.0, 1.0),
    ]
    # heading east (NED pi/2) is yaw 0 in ENU: the identity quaternion
    assert msg.poses[0].pose.orientation.w == pytest.approx(1.0)
    assert all(ps.header.frame_id == "map" and ps.header.stamp == STAMP for ps in msg.poses)


def test_circle__closed_strip_at_the_radius_about_the_enu_centre():
    m = sm.circle_marker("obstacles", 2, [4.0, 1.0], 1.5, STAMP, (1.0, 0.0, 0.0, 1.0))
    assert (m.type, m.action, m.ns, m.id) == (Marker.LINE_STRIP, Marker.ADD, "obstacles", 2)
    pts = np.array([(p.x, p.y) for p in m.points])
    assert len(pts) == sm.CIRCLE_SEGMENTS + 1
    assert pts[0] == pytest.approx(pts[-1])
    assert np.linalg.norm(pts - [1.0, 4.0], axis=1) == pytest.approx(np.full(len(pts), 1.5))


def test_disc_and_polygon_and_arrow():
    d = sm.disc_marker("o", 0, [4.0, 1.0], 0.7, STAMP, (0.5, 0.5, 0.5, 0.8))
    assert d.type == Marker.CYLINDER
    assert (d.pose.position.x, d.pose.position.y) == (1.0, 4.0)
    assert (d.scale.x, d.scale.y) == (1.4, 1.4)
    poly = sm.polygon_marker("s", 1, [[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]], STAMP, (0, 1, 0, 1))
    assert [(p.x, p.y) for p in poly.points] == [(0.0, 0.0), (0.0, 1.0), (2.0, 1.0), (0.0, 0.0)]
    a = sm.arrow_marker("f", 3, [0.0, 0.0], [1.0, 2.0], STAMP, (0, 0, 1, 1))
    assert a.type == Marker.ARROW
    assert [(p.x, p.y) for p in a.points] == [(0.0, 0.0), (1.0, 2.0)]
    assert sm.delete_all_marker(STAMP).action == Marker.DELETEALL


def test_diagnostic_status__levels_values_and_a_bad_level():
    s = sm.diagnostic_status("asv/sim", sm.WARN, "watchdog", {"steps": 3, "dt": 0.123456})
    assert sm.level_of(s) == 1 and (sm.OK, sm.ERROR, sm.STALE) == (0, 2, 3)
    assert [(kv.key, kv.value) for kv in s.values] == [("steps", "3"), ("dt", "0.1235")]
    arr = sm.diagnostic_array(STAMP, [s])
    assert arr.header.stamp == STAMP and arr.status[0].name == "asv/sim"
    with pytest.raises(ValueError, match="level"):
        sm.diagnostic_status("x", 7, "", {})
