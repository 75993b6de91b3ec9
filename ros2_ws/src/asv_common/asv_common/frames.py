"""The one place where the simulator's marine frames become ROS frames (REP 103 / REP 105).

The simulator, the MPC and the custom messages use the marine convention (Fossen):

- world NED: x north, y east, z down; heading psi from north, positive clockwise seen from
  above (towards east);
- body FRD: x forward, y starboard, z down; nu = [u surge, v sway, r yaw rate].

ROS tools expect REP 103: world ENU (x east, y north, z up; yaw from east, positive
counter-clockwise) and body FLU (x forward, y left, z up). The standard topics publish in
``WORLD_FRAME`` ("map", ENU) with the body frame ``BODY_FRAME`` ("base_link", FLU):

    x_enu = y_ned, y_enu = x_ned, yaw_enu = pi/2 - psi_ned
    u_flu = u_frd, v_flu = -v_frd, r_flu = -r_frd

Pure numpy, no ROS import: the message builders (``asv_common.standard_msgs``) and the tests
use it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

WORLD_FRAME = "map"  # ENU (REP 103), fixed at the scenario's origin
ODOM_FRAME = "odom"  # REP 105's odometry frame: the simulator's state is exact, map -> odom = 1
BODY_FRAME = "base_link"  # FLU, the vessel's body
NED_FRAME = "ned"  # the marine world frame of the custom messages (VesselState): map's NED twin
# (x, y, z, w) of map -> ned: the half turn about (1, 1, 0)/sqrt(2) that takes ENU's axes to
# NED's (x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu); the same origin
ENU_TO_NED_QUATERNION = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)


def wrap_angle(angle: float) -> float:
    """angle wrapped to (-pi, pi]."""
    a = math.remainder(float(angle), 2.0 * math.pi)
    return math.pi if a == -math.pi else a


def ned_to_enu_position(position_ned: ArrayLike) -> FloatArray:
    """(north, east) -> (east, north); works on (..., 2) arrays of points."""
    p = np.asarray(position_ned, dtype=float)
    if p.shape[-1] != 2:
        raise ValueError(f"expected (..., 2) positions, got shape {p.shape}")
    return p[..., ::-1].copy()


def ned_to_enu_yaw(psi_ned: float) -> float:
    """Heading from north (clockwise) -> yaw from east (counter-clockwise), in (-pi, pi]."""
    return wrap_angle(math.pi / 2.0 - float(psi_ned))


def ned_to_enu_pose(eta: ArrayLike) -> tuple[float, float, float]:
    """eta = [x_n, y_e, psi] -> (x_east, y_north, yaw_enu)."""
    e = np.asarray(eta, dtype=float)
    if e.shape != (3,):
        raise ValueError(f"eta must have 3 entries, got shape {e.shape}")
    return float(e[1]), float(e[0]), ned_to_enu_yaw(e[2])


def frd_to_flu_twist(nu: ArrayLike) -> tuple[float, float, float]:
    """nu = [u, v, r] in FRD -> (forward, left, yaw rate counter-clockwise) in FLU."""
    n = np.asarray(nu, dtype=float)
    if n.shape != (3,):
        raise ValueError(f"nu must have 3 entries, got shape {n.shape}")
    return float(n[0]), -float(n[1]), -float(n[2])


def frd_to_flu_vector(vector_frd: ArrayLike) -> FloatArray:
    """A planar body vector (x forward, y starboard) -> (x forward, y left)."""
    v = np.asarray(vector_frd, dtype=float)
    if v.shape[-1] != 2:
        raise ValueError(f"expected (..., 2) vectors, got shape {v.shape}")
    return np.stack([v[..., 0], -v[..., 1]], axis=-1)


def body_to_world_enu(eta: ArrayLike, point_frd: ArrayLike) -> FloatArray:
    """A point given in the body (FRD, planar) at pose eta -> its ENU world position."""
    e = np.asarray(eta, dtype=float)
    p = np.asarray(point_frd, dtype=float)
    c, s = math.cos(e[2]), math.sin(e[2])
    north = e[0] + c * p[..., 0] - s * p[..., 1]
    east = e[1] + s * p[..., 0] + c * p[..., 1]
    return np.stack([east, north], axis=-1)


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about +z (ENU up)."""
    half = 0.5 * float(yaw)
    return 0.0, 0.0, math.sin(half), math.cos(half)


__all__ = [
    "BODY_FRAME",
    "ENU_TO_NED_QUATERNION",
    "NED_FRAME",
    "ODOM_FRAME",
    "WORLD_FRAME",
    "body_to_world_enu",
    "frd_to_flu_twist",
    "frd_to_flu_vector",
    "ned_to_enu_pose",
    "ned_to_enu_position",
    "ned_to_enu_yaw",
    "wrap_angle",
    "yaw_quaternion",
]
