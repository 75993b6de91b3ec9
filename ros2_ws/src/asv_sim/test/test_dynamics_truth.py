"""Simulator dynamics against independent truths: exact linear solutions and hand values."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from asv_model.dynamics import thruster_matrix
from asv_sim.sim_config import SimulatorConfig
from asv_sim.simulator import Simulator

DT, SUBSTEPS = 0.5, 4


def _numpy_rk4_step(m, d, thr_cols, s, f, dt=DT, substeps=SUBSTEPS):
    """Independent re-implementation of eq. con-dyn + RK4 in plain numpy."""
    tau = thr_cols @ f
    m_inv = np.linalg.inv(m)

    def rhs(x):
        c, sn = math.cos(x[2]), math.sin(x[2])
        j = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        return np.concatenate([j @ x[3:], m_inv @ (tau - d @ x[3:])])

    h = dt / substeps
    for _ in range(substeps):
        k1 = rhs(s)
        k2 = rhs(s + h / 2 * k1)
        k3 = rhs(s + h / 2 * k2)
        k4 = rhs(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def test_zero_thrust__velocity_decays_as_exact_solution(vessel, quiet_config):
    sim = Simulator(vessel, quiet_config, SimulatorConfig(substeps=SUBSTEPS))
    nu0 = np.array([0.4, 0.1, 0.05])
    sim.reset(seed=0, nu0=nu0)
    a = -np.linalg.solve(vessel.M, vessel.D)  # nu_dot = A nu
    h = DT / SUBSTEPS
    # RK4 on a linear system is exactly the degree-4 Taylor polynomial of exp(h A)
    ha = h * a
    rk4_map = np.eye(3) + ha + ha @ ha / 2 + ha @ ha @ ha / 6 + ha @ ha @ ha @ ha / 24
    rk4_step = np.linalg.matrix_power(rk4_map, SUBSTEPS)
    nu_rk4 = nu0.copy()
    for k in range(1, 121):
        result = sim.step([0.0, 0.0, 0.0], [math.pi / 2, 0.0, 0.0])
        nu_rk4 = rk4_step @ nu_rk4
        exact = scipy.linalg.expm(a * k * DT) @ nu0
        np.testing.assert_allclose(result.state.nu, nu_rk4, rtol=0, atol=1e-14)
        # RK4 global error ~ k (h |lambda|)^5 / 120 |nu|: far below 1e-8 here
        np.testing.assert_allclose(result.state.nu, exact, rtol=0, atol=1e-8)
    assert np.linalg.norm(result.state.nu) < 0.2 * np.linalg.norm(nu0)  # it did decay


@pytest.mark.parametrize("vessel_name", ["vessel", "cybership"])
def test_pure_surge_force__reaches_analytic_steady_speed(vessel_name, request, quiet_config):
    v = request.getfixturevalue(vessel_name)
    sim = Simulator(v, quiet_config)
    sim.reset(seed=0, nu0=[0.0, 0.0, 0.0])
    f = 0.25 * v.f_max[1]  # both azimuths at alpha = 0 (straight ahead): Y = 0, N = 0
    tau_x = 2 * f
    tau_time = v.M[0, 0] / v.D[0, 0]
    steps = int(math.ceil(25 * tau_time / DT))  # e^-25: converged to ~1e-11
    for _ in range(steps):
        result = sim.step([0.0, f, f], [math.pi / 2, 0.0, 0.0])
    u_ss = tau_x / v.D[0, 0]
    assert result.state.nu[0] == pytest.approx(u_ss, rel=1e-9)
    assert abs(result.state.nu[1]) < 1e-12 and abs(result.state.nu[2]) < 1e-12


def test_thruster_matrix__hand_values(vessel):
    s2 = math.sqrt(2) / 2
    cases = {
        (math.pi / 2, 0.0, 0.0): [[0, 1, 1], [1, 0, 0], [3.5, -0.7, 0.7]],
        (math.pi / 2, -math.pi / 2, math.pi / 2): [[0, 0, 0], [1, -1, 1], [3.5, 3.5, -3.5]],
        (math.pi / 2, math.pi, math.pi / 4): [[0, -1, s2], [1, 0, s2], [3.5, 0.7, -2.8 * s2]],
    }
    for alpha, expected in cases.items():
        got = np.array(ca.DM(thruster_matrix(vessel, ca.DM(alpha))))
        np.testing.assert_allclose(got, expected, atol=1e-15)


def test_one_step__matches_independent_numpy_rk4(vessel, quiet_config):
    sim = Simulator(vessel, quiet_config, SimulatorConfig(substeps=SUBSTEPS))
    s0 = np.array([1.0, -2.0, 0.3, 0.35, -0.05, 0.02])
    state = sim.reset(seed=0, eta0=s0[:3], nu0=s0[3:])
    f, alpha = np.array([40.0, 120.0, 80.0]), np.array([math.pi / 2, 0.4, -0.6])
    cols = np.array(
        [
            [math.cos(a), math.sin(a), t.lx * math.sin(a) - t.ly * math.cos(a)]
            for a, t in zip(alpha, vessel.thrusters, strict=True)
        ]
    ).T
    for _ in range(20):
        expected = _numpy_rk4_step(vessel.M, vessel.D, cols, np.array(state.s), f)
        state = sim.step(f, alpha).state
        np.testing.assert_allclose(state.s, expected, rtol=0, atol=1e-12)


def test_cybership__loads_and_simulates(cybership, quiet_config):
    assert cybership.name == "cybership_ii" and cybership.n_thrusters == 3
    sim = Simulator(cybership, quiet_config)
    sim.reset(seed=3)
    for _ in range(50):
        result = sim.step([0.4, 1.0, 1.5], [math.pi / 2, 0.2, -0.2])
    assert np.all(np.isfinite(result.state.s))
    assert result.state.nu[0] > 0.5  # u_ss ~ 3.4 m/s, time constant 36 s: ~1.7 m/s after 25 s
