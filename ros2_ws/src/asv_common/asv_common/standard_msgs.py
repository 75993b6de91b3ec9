"""Builders of the standard messages (nav_msgs, visualization_msgs, diagnostic_msgs) from the
stack's marine quantities: one definition for the simulator, the controller, the learner and
the recorder. Every position and heading goes through ``asv_common.frames`` (NED -> ENU map
frame, FRD -> FLU body frame); nothing here publishes (no rclpy node).

Markers lie on the water plane z = 0 of the ``map`` frame; circles and polygons are closed
LINE_STRIPs (what RViz and Foxglove draw as outlines), solid shapes CYLINDERs, vectors ARROWs
given by their two end points.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import Odometry, Path
from numpy.typing import ArrayLike
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker

from asv_common import frames

Rgba = tuple[float, float, float, float]
CIRCLE_SEGMENTS = 72

# diagnostic levels as ints (the generated constants are one-byte ``bytes``)
OK, WARN, ERROR, STALE = (
    DiagnosticStatus.OK[0],
    DiagnosticStatus.WARN[0],
    DiagnosticStatus.ERROR[0],
    DiagnosticStatus.STALE[0],
)


def pose_of(eta: ArrayLike) -> Pose:
    """The ENU pose of a NED pose eta = [x_n, y_e, psi]."""
    x_n, y_e, psi = (float(v) for v in eta)
    half = 0.5 * frames.ned_to_enu_yaw(psi)
    return Pose(
        position=Point(x=y_e, y=x_n),
        orientation=Quaternion(z=math.sin(half), w=math.cos(half)),
    )


def set_pose(pose: Pose, eta: ArrayLike) -> None:
    """Write the ENU pose of eta into an existing Pose (cheaper than a new one: the stack
    updates its per-step messages in place)."""
    x_n, y_e, psi = (float(v) for v in eta)
    half = 0.5 * frames.ned_to_enu_yaw(psi)
    pose.position.x, pose.position.y = y_e, x_n
    pose.orientation.z, pose.orientation.w = math.sin(half), math.cos(half)


def set_odometry(msg: Odometry, eta: ArrayLike, nu: ArrayLike, stamp: Time) -> None:
    """``odometry`` written into an existing message."""
    msg.header.stamp = stamp
    set_pose(msg.pose.pose, eta)
    u, v, r = frames.frd_to_flu_twist(nu)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = u, v, r


def pose_stamped(eta: ArrayLike, stamp: Time, header: Header | None = None) -> PoseStamped:
    """``header``: share one (e.g. the path's) instead of building another."""
    if header is None:
        header = Header(stamp=stamp, frame_id=frames.WORLD_FRAME)
    return PoseStamped(header=header, pose=pose_of(eta))


def odometry(eta: ArrayLike, nu: ArrayLike, stamp: Time) -> Odometry:
    """Pose in ``map`` (ENU), twist in ``base_link`` (FLU), as nav_msgs/Odometry defines them.
    The simulator's state is exact: the covariances stay zero."""
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id = stamp, frames.WORLD_FRAME
    msg.child_frame_id = frames.BODY_FRAME
    msg.pose.pose = pose_of(eta)
    u, v, r = frames.frd_to_flu_twist(nu)
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.angular.z = u, v, r
    return msg


def path(etas: Iterable[ArrayLike], stamp: Time) -> Path:
    """A nav_msgs/Path through NED poses (each pose stamped like the path)."""
    header = Header(stamp=stamp, frame_id=frames.WORLD_FRAME)
    return Path(header=header, poses=[pose_stamped(e, stamp, header) for e in etas])


def _point(xy_enu: ArrayLike, z: float = 0.0) -> Point:
    p = Point()
    p.x, p.y, p.z = float(xy_enu[0]), float(xy_enu[1]), float(z)
    return p


def _marker(
    ns: str, marker_id: int, kind: int, stamp: Time, rgba: Rgba, lifetime: float = 0.0
) -> Marker:
    m = Marker()
    m.header.stamp, m.header.frame_id = stamp, frames.WORLD_FRAME
    m.ns, m.id, m.type, m.action = ns, int(marker_id), kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    m.lifetime = Duration(sec=int(lifetime), nanosec=int(round((lifetime % 1.0) * 1e9)))
    return m


def circle_marker(
    ns: str,
    marker_id: int,
    center_ned: ArrayLike,
    radius: float,
    stamp: Time,
    rgba: Rgba,
    line_width: float = 0.08,
) -> Marker:
    """A circle of ``radius`` about a NED point, as a closed LINE_STRIP."""
    m = _marker(ns, marker_id, Marker.LINE_STRIP, stamp, rgba)
    m.scale.x = line_width
    c = frames.ned_to_enu_position(np.asarray(center_ned, dtype=float)[:2])
    angles = np.linspace(0.0, 2.0 * math.pi, CIRCLE_SEGMENTS + 1)
    m.points = [_point(c + radius * np.array([math.cos(a), math.sin(a)])) for a in angles]
    return m


def disc_marker(
    ns: str,
    marker_id: int,
    center_ned: ArrayLike,
    radius: float,
    stamp: Time,
    rgba: Rgba,
    height: float = 0.5,
) -> Marker:
    """A solid disc (CYLINDER) of ``radius`` about a NED point, standing on the water."""
    m = _marker(ns, marker_id, Marker.CYLINDER, stamp, rgba)
    c = frames.ned_to_enu_position(np.asarray(center_ned, dtype=float)[:2])
    m.pose.position = _point(c, z=height / 2.0)
    m.scale.x = m.scale.y = 2.0 * float(radius)
    m.scale.z = height
    return m


def box_marker(
    ns: str,
    marker_id: int,
    eta: ArrayLike,
    length: float,
    width: float,
    stamp: Time,
    rgba: Rgba,
    height: float = 0.3,
) -> Marker:
    """A box (CUBE) of ``length`` along the heading of the NED pose eta, ``width`` across."""
    m = _marker(ns, marker_id, Marker.CUBE, stamp, rgba)
    m.pose = pose_of(eta)
    m.pose.position.z = height / 2.0
    m.scale.x, m.scale.y, m.scale.z = float(length), float(width), height
    return m


def polygon_marker(
    ns: str,
    marker_id: int,
    vertices_ned: ArrayLike,
    stamp: Time,
    rgba: Rgba,
    line_width: float = 0.08,
) -> Marker:
    """A closed polygon through NED vertices (LINE_STRIP back to the first)."""
    m = _marker(ns, marker_id, Marker.LINE_STRIP, stamp, rgba)
    m.scale.x = line_width
    pts = frames.ned_to_enu_position(np.asarray(vertices_ned, dtype=float).reshape(-1, 2))
    m.points = [_point(p) for p in [*pts, pts[0]]]
    return m


def arrow_marker(
    ns: str,
    marker_id: int,
    start_enu: ArrayLike,
    end_enu: ArrayLike,
    stamp: Time,
    rgba: Rgba,
    shaft: float = 0.12,
) -> Marker:
    """An ARROW from ``start_enu`` to ``end_enu`` (already in the map frame)."""
    m = _marker(ns, marker_id, Marker.ARROW, stamp, rgba)
    m.points = [_point(start_enu, 0.1), _point(end_enu, 0.1)]
    m.scale.x, m.scale.y, m.scale.z = shaft, 2.0 * shaft, 2.0 * shaft
    return m


def delete_all_marker(stamp: Time) -> Marker:
    """The first marker of an array that replaces everything shown before."""
    m = Marker()
    m.header.stamp, m.header.frame_id = stamp, frames.WORLD_FRAME
    m.action = Marker.DELETEALL
    return m


def diagnostic_status(
    name: str,
    level: int,
    message: str,
    values: Mapping[str, Any],
    hardware_id: str = "",
) -> DiagnosticStatus:
    """One DiagnosticStatus; values are written with str() (floats with 4 significant
    digits)."""
    if level not in (OK, WARN, ERROR, STALE):
        raise ValueError(f"level must be OK, WARN, ERROR or STALE, got {level!r}")
    status = DiagnosticStatus()
    status.level = bytes([level])
    status.name, status.message, status.hardware_id = name, message, hardware_id
    status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
    return status


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def diagnostic_array(stamp: Time, statuses: Sequence[DiagnosticStatus]) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg


def level_of(status: DiagnosticStatus) -> int:
    """The level as an int (the generated field is a one-byte ``bytes``)."""
    return status.level[0]


__all__ = [
    "ERROR",
    "OK",
    "STALE",
    "WARN",
    "arrow_marker",
    "box_marker",
    "circle_marker",
    "delete_all_marker",
    "diagnostic_array",
    "diagnostic_status",
    "disc_marker",
    "level_of",
    "odometry",
    "path",
    "polygon_marker",
    "pose_of",
    "pose_stamped",
    "set_odometry",
    "set_pose",
]
