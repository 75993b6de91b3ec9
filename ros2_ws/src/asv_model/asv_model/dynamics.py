"""The one dynamics definition (paper eq. ``con-dyn``, ``T(alpha)``), shared by simulator and MPC.

Everything is written with CasADi operations, so the same expressions are used symbolically by
the MPC (SX graphs) and numerically by the simulator (CasADi Functions evaluated on numbers).
State s = [x, y, psi, u, v, r]; generalised force tau = [X, Y, N] in the body frame.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from asv_model.vessel import VesselConfig

Sym = ca.SX | ca.MX | ca.DM


def rotation(psi: Sym) -> Sym:
    """J(psi): body velocities to NED rates (eq. con-dyn)."""
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def thruster_matrix_from_directions(vessel: VesselConfig, cos_a: Sym, sin_a: Sym) -> Sym:
    """T with column i = [c_i, s_i, lx_i s_i - ly_i c_i] (eq. T(alpha)) for given directions."""
    cols = []
    for i, t in enumerate(vessel.thrusters):
        c, s = cos_a[i], sin_a[i]
        cols.append(ca.vertcat(c, s, t.lx * s - t.ly * c))
    return ca.horzcat(*cols)


def thruster_matrix(vessel: VesselConfig, alpha: Sym) -> Sym:
    """T(alpha) of eq. T(alpha)."""
    return thruster_matrix_from_directions(vessel, ca.cos(alpha), ca.sin(alpha))


def thrust_polar(vessel: VesselConfig, force: Sym, alpha: Sym) -> Sym:
    """tau = T(alpha) f."""
    return ca.mtimes(thruster_matrix(vessel, alpha), force)


def cartesian_dim(vessel: VesselConfig) -> int:
    """Action dimension in Cartesian coordinates: 1 per tunnel, 2 (f_x, f_y) per azimuth."""
    return sum(1 if t.kind == "tunnel" else 2 for t in vessel.thrusters)


def cartesian_components(vessel: VesselConfig, u: Sym) -> list[tuple[Sym, Sym]]:
    """Split a Cartesian action into per-thruster body-frame force components (f_x, f_y)."""
    parts: list[tuple[Sym, Sym]] = []
    k = 0
    for t in vessel.thrusters:
        if t.kind == "tunnel":
            parts.append((u[k] * math.cos(t.alpha), u[k] * math.sin(t.alpha)))
            k += 1
        else:
            parts.append((u[k], u[k + 1]))
            k += 2
    return parts


def thrust_cartesian(vessel: VesselConfig, u: Sym) -> Sym:
    """tau for a Cartesian action: the same T(alpha) f, written linearly in (f_x, f_y)."""
    x = y = n = 0
    for t, (fx, fy) in zip(vessel.thrusters, cartesian_components(vessel, u), strict=False):
        x = x + fx
        y = y + fy
        n = n + t.lx * fy - t.ly * fx
    return ca.vertcat(x, y, n)


def singularity_penalty_from_matrix(
    thr: Sym, rho: float, epsilon: float, weights: tuple[float, ...]
) -> Sym:
    """xi = rho / (epsilon + det(T W^-1 T^T)) (paper, singular configuration penalty)."""
    w_inv = ca.diag(ca.DM([1.0 / w for w in weights]))
    return rho / (epsilon + ca.det(ca.mtimes([thr, w_inv, thr.T])))


def continuous_dynamics(vessel: VesselConfig, state: Sym, tau: Sym) -> Sym:
    """s_dot = [J(psi) nu; M^-1 (tau - D nu)] (eq. con-dyn)."""
    nu = state[3:6]
    m_inv = ca.DM(np.linalg.inv(vessel.M))
    d = ca.DM(vessel.D)
    eta_dot = ca.mtimes(rotation(state[2]), nu)
    nu_dot = ca.mtimes(m_inv, tau - ca.mtimes(d, nu))
    return ca.vertcat(eta_dot, nu_dot)


def rk4(vessel: VesselConfig, state: Sym, tau: Sym, dt: float, substeps: int = 1) -> Sym:
    """Classical RK4 over dt with tau held (zero-order hold), in ``substeps`` equal sub-steps."""
    h = dt / substeps
    x = state
    for _ in range(substeps):
        k1 = continuous_dynamics(vessel, x, tau)
        k2 = continuous_dynamics(vessel, x + h / 2 * k1, tau)
        k3 = continuous_dynamics(vessel, x + h / 2 * k2, tau)
        k4 = continuous_dynamics(vessel, x + h * k3, tau)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def discrete_dynamics(vessel: VesselConfig, dt: float, substeps: int = 1) -> ca.Function:
    """F(s, tau) -> s+ as a CasADi Function (SX), the discretised system of eq. df."""
    s = ca.SX.sym("s", 6)
    tau = ca.SX.sym("tau", 3)
    return ca.Function("F", [s, tau], [rk4(vessel, s, tau, dt, substeps)], ["s", "tau"], ["s_next"])


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Wrap to (-pi, pi]."""
    wrapped = np.mod(np.asarray(angle) + math.pi, 2 * math.pi) - math.pi
    wrapped = np.where(wrapped == -math.pi, math.pi, wrapped)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def wrap_azimuth(vessel: VesselConfig, alpha: np.ndarray) -> np.ndarray:
    """Express each azimuth angle in its allowed range [centre - alpha_max, centre + alpha_max].

    Angles are first taken modulo 2 pi around the range centre; an angle inside the forbidden
    sector (possible only within solver tolerance) is moved to the nearest range limit.
    Tunnel angles are set to their fixed value.
    """
    out = np.array(alpha, dtype=float)
    for i, t in enumerate(vessel.thrusters):
        if t.kind == "tunnel":
            out[i] = t.alpha
            continue
        rel = wrap_angle(out[i] - t.alpha)
        out[i] = t.alpha + float(np.clip(rel, -t.alpha_max, t.alpha_max))
    return out


def cartesian_to_polar(
    vessel: VesselConfig,
    u: np.ndarray,
    previous_alpha: np.ndarray | None = None,
    idle: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """(f, alpha) of a Cartesian action. An azimuth with |f| <= idle keeps ``previous_alpha``."""
    u = np.asarray(u, dtype=float)
    force = np.zeros(vessel.n_thrusters)
    alpha = np.zeros(vessel.n_thrusters)
    k = 0
    for i, t in enumerate(vessel.thrusters):
        if t.kind == "tunnel":
            force[i] = u[k]
            alpha[i] = t.alpha
            k += 1
            continue
        fx, fy = u[k], u[k + 1]
        k += 2
        force[i] = math.hypot(fx, fy)
        if force[i] <= idle and previous_alpha is not None:
            alpha[i] = previous_alpha[i]
        else:
            alpha[i] = math.atan2(fy, fx) if force[i] > 0 else 0.0
    return force, wrap_azimuth(vessel, alpha)


def polar_to_cartesian(vessel: VesselConfig, force: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Cartesian action of (f, alpha)."""
    u = []
    for i, t in enumerate(vessel.thrusters):
        if t.kind == "tunnel":
            u.append(float(force[i]))
        else:
            u.extend([force[i] * math.cos(alpha[i]), force[i] * math.sin(alpha[i])])
    return np.array(u)
