"""The simulator's world as standard messages: obstacles, the safe docking region S, the
docking pose, the reference path and the thrusters with their applied forces (issue 15).
Pure builders over ``Scenario`` / ``VesselConfig`` (no rclpy node); the frames and message
shapes come from ``asv_common.standard_msgs``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Path
from numpy.typing import ArrayLike, NDArray
from visualization_msgs.msg import MarkerArray

from asv_common import frames
from asv_common import standard_msgs as sm
from asv_model.scenario import Scenario
from asv_model.vessel import VesselConfig

GREY = (0.45, 0.45, 0.45, 0.9)
RED = (0.9, 0.1, 0.1, 1.0)
GREEN = (0.1, 0.75, 0.2, 1.0)
BLUE = (0.15, 0.35, 0.95, 1.0)
ORANGE = (1.0, 0.55, 0.0, 1.0)
HULL = (0.85, 0.85, 0.95, 0.6)
R0 = (0.3, 0.3, 0.9, 0.35)
HULL_BEAM = 0.22  # beam / length of the drawn hull (the vessel files give only the length)

FORCE_ARROW_LENGTH = 2.0  # m of arrow at a thruster's f_max (each thruster its own scale)
PATH_SAMPLES = 120


def safe_region_vertices(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """The vertices (NED, counter-clockwise seen from above in ENU) of the bounded polygon
    S = {p | A p <= b}: every pairwise intersection of its edges that satisfies all rows."""
    a, b = np.asarray(a, dtype=float).reshape(-1, 2), np.asarray(b, dtype=float)
    points = []
    for i, j in itertools.combinations(range(len(b)), 2):
        m = a[[i, j]]
        if abs(np.linalg.det(m)) < 1e-12:
            continue  # parallel edges
        p = np.linalg.solve(m, b[[i, j]])
        if np.all(a @ p <= b + 1e-9):
            points.append(p)
    if len(points) < 3:
        raise ValueError("S = {A p <= b} is not a bounded polygon")
    pts = np.unique(np.round(np.array(points), 9), axis=0)
    centre = pts.mean(axis=0)
    enu = frames.ned_to_enu_position(pts - centre)
    return pts[np.argsort(np.arctan2(enu[:, 1], enu[:, 0]))]


def scenario_markers(scenario: Scenario, stamp: Time) -> MarkerArray:
    """Obstacles (solid r_n, red outline at r_n + r0: the collision boundary of the vessel's
    centre), S (green outline) and the docking pose (blue arrow, 2 m along its heading)."""
    r0 = scenario.vessel_radius
    markers = [sm.delete_all_marker(stamp)]
    for n, (centre, radius) in enumerate(
        zip(scenario.obstacle_centers, scenario.obstacle_radii, strict=True)
    ):
        markers.append(sm.disc_marker("obstacles", n, centre, radius, stamp, GREY))
        markers.append(sm.circle_marker("collision_boundary", n, centre, radius + r0, stamp, RED))
    vertices = safe_region_vertices(scenario.safe_region_a, scenario.safe_region_b)
    markers.append(sm.polygon_marker("safe_region", 0, vertices, stamp, GREEN))
    dock = scenario.dock_pose
    start = frames.ned_to_enu_position(dock[:2])
    end = frames.body_to_world_enu(dock, [2.0, 0.0])
    markers.append(sm.arrow_marker("dock", 0, start, end, stamp, BLUE, shaft=0.2))
    return MarkerArray(markers=markers)


def reference_path(scenario: Scenario, stamp: Time) -> Path:
    """The scenario's path (Bezier, PATH_SAMPLES poses headed along its tangent), then the
    docking pose."""
    s = np.linspace(0.0, scenario.path.length, PATH_SAMPLES)
    points = scenario.path.point_at_arclength(s)
    step = np.diff(points, axis=0)
    heading = np.arctan2(step[:, 1], step[:, 0])
    heading = np.append(heading, heading[-1])
    etas = [[p[0], p[1], h] for p, h in zip(points, heading, strict=True)]
    return sm.path([*etas, scenario.dock_pose], stamp)


def thruster_markers(
    vessel: VesselConfig, eta: ArrayLike, force: ArrayLike, alpha: ArrayLike, stamp: Time
) -> MarkerArray:
    """The hull (a box of the vessel's length, HULL_BEAM of it wide, along the heading), the
    disc of radius r0 the mission's obstacle distances use, and per thruster an arrow from
    its position along its applied force f (N) at azimuth alpha: FORCE_ARROW_LENGTH m at
    the thruster's largest |f|. Built once per node; ``set_thruster_markers`` updates it
    with every state."""
    eta = np.asarray(eta, dtype=float)
    hull = sm.box_marker("hull", 0, eta, vessel.length, HULL_BEAM * vessel.length, stamp, HULL)
    radius = sm.disc_marker("r0", 0, eta[:2], vessel.radius, stamp, R0, height=0.05)
    markers = [hull, radius]
    for i, t in enumerate(vessel.thrusters):
        markers.append(sm.arrow_marker(f"thruster/{t.name}", i, [0, 0], [0, 0], stamp, ORANGE))
    msg = MarkerArray(markers=markers)
    set_thruster_markers(msg, vessel, eta, force, alpha, stamp)
    return msg


def set_thruster_markers(
    msg: MarkerArray,
    vessel: VesselConfig,
    eta: ArrayLike,
    force: ArrayLike,
    alpha: ArrayLike,
    stamp: Time,
) -> None:
    """Write the hull position and the force arrows of a state into ``thruster_markers``'s
    message in place (a new one costs ~1 ms per step in Python)."""
    x_n, y_e, psi = (float(v) for v in eta)
    c, s = math.cos(psi), math.sin(psi)
    hull, radius, arrows = msg.markers[0], msg.markers[1], msg.markers[2:]
    for m in (hull, radius):
        m.header.stamp = stamp
        m.pose.position.x, m.pose.position.y = y_e, x_n  # ENU (asv_common.frames)
    half = 0.5 * frames.ned_to_enu_yaw(psi)
    hull.pose.orientation.z, hull.pose.orientation.w = math.sin(half), math.cos(half)
    for marker, t, f, a in zip(arrows, vessel.thrusters, force, alpha, strict=True):
        length = FORCE_ARROW_LENGTH * float(f) / max(abs(t.f_min), abs(t.f_max), 1e-12)
        head_x = t.lx + length * math.cos(float(a))
        head_y = t.ly + length * math.sin(float(a))
        marker.header.stamp = stamp
        # body FRD (x, y) at pose eta -> ENU (east, north), as frames.body_to_world_enu
        tail, head = marker.points
        tail.x, tail.y = y_e + s * t.lx + c * t.ly, x_n + c * t.lx - s * t.ly
        head.x, head.y = y_e + s * head_x + c * head_y, x_n + c * head_x - s * head_y


__all__ = [
    "reference_path",
    "safe_region_vertices",
    "scenario_markers",
    "set_thruster_markers",
    "thruster_markers",
]
