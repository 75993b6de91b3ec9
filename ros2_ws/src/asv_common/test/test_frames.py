"""asv_common.frames against hand-computed poses (REP 103: ENU world, FLU body)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asv_common import frames


@pytest.mark.parametrize(
    ("psi_ned", "yaw_enu", "what"),
    [
        (0.0, math.pi / 2, "heading north points along +y (north) in ENU"),
        (math.pi / 2, 0.0, "heading east points along +x (east) in ENU"),
        (math.pi, -math.pi / 2, "heading south points along -y"),
        (-math.pi / 2, math.pi, "heading west points along -x (yaw pi, not -pi)"),
        (math.pi / 4, math.pi / 4, "north-east stays north-east"),
        (3 * math.pi / 4, -math.pi / 4, "south-east: yaw -45 deg"),
    ],
)
def test_yaw__compass_headings(psi_ned, yaw_enu, what):
    assert frames.ned_to_enu_yaw(psi_ned) == pytest.approx(yaw_enu, abs=1e-12), what


def test_pose__north_east_swap_and_the_heading_direction_vector():
    x_e, y_n, yaw = frames.ned_to_enu_pose([10.0, 3.0, 0.0])  # 10 m north, 3 m east, heading N
    assert (x_e, y_n) == (3.0, 10.0)
    # the vessel's forward direction in ENU: heading north is +y
    assert (math.cos(yaw), math.sin(yaw)) == pytest.approx((0.0, 1.0), abs=1e-12)


def test_quaternion__of_the_heading_north_pose():
    qx, qy, qz, qw = frames.yaw_quaternion(frames.ned_to_enu_yaw(0.0))
    assert (qx, qy) == (0.0, 0.0)
    assert (qz, qw) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    # rotating the body x axis by q gives +y (north)
    rot_x = (1 - 2 * qz * qz, 2 * qz * qw)
    assert rot_x == pytest.approx((0.0, 1.0), abs=1e-12)


def test_twist__starboard_and_clockwise_become_left_and_counter_clockwise_negative():
    # moving forward 2 m/s, drifting to starboard 0.5 m/s, turning to starboard 0.1 rad/s
    assert frames.frd_to_flu_twist([2.0, 0.5, 0.1]) == (2.0, -0.5, -0.1)


def test_body_point__a_thruster_aft_and_to_starboard():
    # vessel at 5 m north, 1 m east, heading east; a point 2 m aft, 1 m to starboard
    # (starboard of an east-heading vessel is south): world north 5 - 1, east 1 - 2
    p = frames.body_to_world_enu([5.0, 1.0, math.pi / 2], [-2.0, 1.0])
    assert p == pytest.approx([-1.0, 4.0])


def test_yaw_of_a_body_vector_matches_the_enu_yaw_of_the_pose():
    rng = np.random.default_rng(3)
    for _ in range(20):
        eta = np.array([*rng.normal(size=2), rng.uniform(-math.pi, math.pi)])
        ahead = frames.body_to_world_enu(eta, [1.0, 0.0]) - frames.body_to_world_enu(
            eta, [0.0, 0.0]
        )
        _, _, yaw = frames.ned_to_enu_pose(eta)
        assert abs(frames.wrap_angle(math.atan2(ahead[1], ahead[0]) - yaw)) < 1e-9


def test_positions__arrays_of_points_and_bad_shapes():
    pts = frames.ned_to_enu_position([[1.0, 2.0], [3.0, 4.0]])
    assert pts.tolist() == [[2.0, 1.0], [4.0, 3.0]]
    with pytest.raises(ValueError, match="positions"):
        frames.ned_to_enu_position([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="eta"):
        frames.ned_to_enu_pose([1.0, 2.0])
    assert frames.frd_to_flu_vector([[1.0, 2.0]]).tolist() == [[1.0, -2.0]]


def test_wrap_angle__half_open_interval():
    assert frames.wrap_angle(-math.pi) == math.pi
    assert frames.wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert frames.wrap_angle(2 * math.pi + 0.1) == pytest.approx(0.1)
