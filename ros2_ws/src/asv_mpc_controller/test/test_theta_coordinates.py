"""theta's normalised coordinates per vessel (issue 14): theta_a's unit is a fraction of the
vessel's thrust, so CyberShip II (2 N azimuths) is perturbed by centinewtons, not by the
default vessel's 5 N; the controller offers its vessel's scale as a read-only parameter."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter

from asv_common import names
from asv_common.config_io import ConfigError, config_path
from asv_model.scenario import PACKAGE_DIR as MODEL_DIR
from asv_model.vessel import load_vessel
from asv_mpc_controller.theta import (
    DEFAULT_COORDINATES,
    THETA,
    THETA_0,
    THETA_LOWER,
    THETA_SCALE,
    THETA_UPPER,
    ThetaCoordinates,
    coordinates_for_vessel,
    theta_scale,
)

A = THETA.slices()["theta_a"]


def test_default_vessel__keeps_the_former_constants():
    # the scale every earlier learning figure was measured in: 5 N, 5 N, 3.5 m x 5 N
    np.testing.assert_array_equal(THETA_SCALE[A], [5.0, 5.0, 17.5])
    np.testing.assert_array_equal(coordinates_for_vessel(load_vessel()).scale, THETA_SCALE)
    rest = np.ones(THETA.size, dtype=bool)
    rest[A] = False
    np.testing.assert_array_equal(THETA_SCALE[rest], THETA_0[rest])  # weights: theta_0 itself


def test_cybership2__theta_a_scale_is_a_fraction_of_its_thrust():
    vessel = load_vessel(config_path(MODEL_DIR, "vessel_cybership2.yaml"))
    scale = coordinates_for_vessel(vessel).scale
    f_max = max(t.f_max for t in vessel.thrusters)  # 2 N
    lever = max(abs(t.lx) for t in vessel.thrusters)  # 0.5 m
    np.testing.assert_allclose(scale[A], [0.025 * f_max, 0.025 * f_max, 0.025 * f_max * lever])
    assert scale[A][0] / THETA_SCALE[A][0] == pytest.approx(2.0 / 200.0)
    np.testing.assert_array_equal(np.delete(scale, np.r_[A]), np.delete(THETA_SCALE, np.r_[A]))


def test_coordinates__round_trip_step_in_the_box_and_bad_values_refused():
    c = ThetaCoordinates(theta_scale(2.0, 0.5))
    z = np.linspace(-0.3, 0.3, THETA.size)
    np.testing.assert_allclose(c.to_normalized(c.from_normalized(z)), z)
    # a step of 0.1 along theta_a[0] moves theta_a[0] by 0.1 x 0.05 N
    dz = np.zeros(THETA.size)
    dz[A.start] = 0.1
    moved = c.moved(THETA_0, dz)
    assert moved[A.start] - THETA_0[A.start] == pytest.approx(0.005)
    np.testing.assert_allclose(c.distance(moved, THETA_0), dz, atol=1e-15)
    # projected onto the box
    far = c.moved(THETA_0, np.full(THETA.size, 1e9))
    np.testing.assert_array_equal(far, THETA_UPPER)
    np.testing.assert_array_equal(c.moved(THETA_0, np.full(THETA.size, -1e9)), THETA_LOWER)
    assert ThetaCoordinates(c.scale.copy()) == c and c != DEFAULT_COORDINATES
    with pytest.raises(ValueError, match="scale must be > 0"):
        ThetaCoordinates(np.zeros(THETA.size))
    with pytest.raises(ValueError, match="scale must be 14 finite"):
        ThetaCoordinates(np.ones(3))
    with pytest.raises(ValueError, match="largest_force"):
        theta_scale(0.0, 1.0)


def test_controller_node__offers_its_vessels_scale_read_only(ros_context):
    from asv_mpc_controller.controller_node import MpcControllerNode

    path = str(config_path(MODEL_DIR, "vessel_cybership2.yaml"))
    ctrl = MpcControllerNode(
        context=ros_context,
        parameter_overrides=[Parameter("vessel_file", value=path)],
        autostart=False,  # the parameter exists before the MPC is built
    )
    try:
        expected = coordinates_for_vessel(load_vessel(path)).scale
        value = np.asarray(ctrl.get_parameter(names.THETA_SCALE_PARAMETER).value)
        np.testing.assert_array_equal(value, expected)
        result = ctrl.set_parameters([Parameter(names.THETA_SCALE_PARAMETER, value=[1.0] * 14)])
        assert not result[0].successful and "read-only" in result[0].reason
        np.testing.assert_array_equal(ctrl.get_parameter(names.THETA_SCALE_PARAMETER).value, value)
    finally:
        ctrl.destroy_node()
    with pytest.raises(ConfigError, match="theta_scale: derived from the vessel"):
        MpcControllerNode(
            context=ros_context,
            parameter_overrides=[Parameter(names.THETA_SCALE_PARAMETER, value=[1.0] * 14)],
            autostart=False,
        )
