"""The rigid-body hub: the 1-junction on which every force contributor acts.

State x = [x, y, z (NED, m), q0, q1, q2, q3 (body to NED), u, v, w, p, q, r]
(13 values). The hub sums the contributors' body-frame generalised forces and
integrates

    M nu_r_dot + C_RB(nu_r) nu_r + C_A(nu_r) nu_r = tau,   M = M_RB + M_A,
    nu_dot = nu_r_dot + nu_c_dot,

with nu_r = nu - nu_c the velocity relative to the water (Fossen 2021,
eq. 10.137 and Property 10.1: exact for a constant, irrotational current;
for a slowly varying current the current's own acceleration is neglected,
as in Fossen's MSS). Kinematics: p_dot = R(q) v, q_dot = T(q) w.
"""

from __future__ import annotations

import math
from typing import Protocol, Sequence

import numpy as np
from numba import njit

from .environment import Environment
from .kinematics import (euler_to_quat, mass_matrix_rb, quat_derivative,
                         quat_to_euler, quat_to_rotation)

__all__ = ["RigidBody", "PlantState", "ForceContributor", "STATE_SIZE", "initial_state", "rk4_increment"]

STATE_SIZE = 13
_ZERO6 = np.zeros(6)


class PlantState:
    """What a contributor or a sensor sees of the vehicle at one instant (read only).

    ``x`` is the 13-vector, ``R`` body to NED, ``nu_r`` the velocity relative
    to the water (body frame), ``current_ned`` the current (m/s), ``internal``
    the actuator and contact states the contributors report.
    """

    __slots__ = ("t", "x", "R", "nu_r", "current_ned", "internal")

    def __init__(self, t: float, x: np.ndarray, R: np.ndarray, nu_r: np.ndarray, current_ned: np.ndarray,
                 internal: dict[str, float] | None = None) -> None:
        self.t = t
        self.x = x
        self.R = R
        self.nu_r = nu_r
        self.current_ned = current_ned
        self.internal = internal if internal is not None else {}

    @property
    def position(self) -> np.ndarray:
        return self.x[0:3]

    @property
    def quaternion(self) -> np.ndarray:
        return self.x[3:7]

    @property
    def nu(self) -> np.ndarray:
        return self.x[7:13]

    @property
    def depth(self) -> float:
        return float(self.x[2])

    def euler(self) -> np.ndarray:
        """(phi, theta, psi) ZYX, rad."""
        return quat_to_euler(self.x[3:7])

    def eta(self) -> np.ndarray:
        return np.concatenate((self.x[0:3], quat_to_euler(self.x[3:7])))


class ForceContributor(Protocol):
    """One sub-model on the hub: a pure ``force(state, inputs, env) -> tau`` (body frame, 6-vector).

    ``advance`` updates the contributor's own slow state (actuator lags, servo
    angles) once per integration step; ``internal`` reports those states.
    """

    name: str

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray: ...

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None: ...

    def internal(self) -> dict[str, float]: ...


class Contributor:
    """A convenient base: no internal state."""

    name = "contributor"

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__} must implement force(state, inputs, env)")

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        return None

    def internal(self) -> dict[str, float]:
        return {}


@njit(cache=True)
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> tuple:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _matvec(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """a @ v for the small matrices of the hub, summed left to right (no BLAS call: it costs more than the sum)."""
    n, m = a.shape
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += a[i, j] * v[j]
        out[i] = s
    return out


@njit(cache=True)
def _derivative(minv: np.ndarray, ma: np.ndarray, body: np.ndarray,
                x: np.ndarray, r: np.ndarray, nu_r: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """x_dot from the summed generalised force (eq. 10.137 and the kinematics).

    ``body`` packs m, r_g (3) and I_o (3x3, row-major). C_RB(nu_r) nu_r is
    eq. 3.63 and C_A(nu_r) nu_r eq. 6.43, written out as cross products.
    """
    m = body[0]
    gx, gy, gz = body[1], body[2], body[3]
    u, v, w, p, q, rr = nu_r[0], nu_r[1], nu_r[2], nu_r[3], nu_r[4], nu_r[5]
    # C_RB nu = [m w x v - m w x (w x r_g)... in the form m S(w) v - m S(w) S(r_g) w, m S(r_g) S(w) v - S(I_o w) w]
    wv = _cross(p, q, rr, u, v, w)
    rgw = _cross(gx, gy, gz, p, q, rr)
    wrgw = _cross(p, q, rr, rgw[0], rgw[1], rgw[2])
    rgwv = _cross(gx, gy, gz, wv[0], wv[1], wv[2])
    io_w0 = body[4] * p + body[5] * q + body[6] * rr
    io_w1 = body[7] * p + body[8] * q + body[9] * rr
    io_w2 = body[10] * p + body[11] * q + body[12] * rr
    iow_w = _cross(io_w0, io_w1, io_w2, p, q, rr)
    c = np.empty(6)
    c[0] = m * (wv[0] - wrgw[0])
    c[1] = m * (wv[1] - wrgw[1])
    c[2] = m * (wv[2] - wrgw[2])
    c[3] = m * rgwv[0] - iow_w[0]
    c[4] = m * rgwv[1] - iow_w[1]
    c[5] = m * rgwv[2] - iow_w[2]
    # C_A nu = [-a1 x w, -a1 x v - a2 x w] with a = M_A nu
    a = _matvec(ma, nu_r)
    a1w = _cross(a[0], a[1], a[2], p, q, rr)
    a1v = _cross(a[0], a[1], a[2], u, v, w)
    a2w = _cross(a[3], a[4], a[5], p, q, rr)
    c[0] -= a1w[0]
    c[1] -= a1w[1]
    c[2] -= a1w[2]
    c[3] -= a1v[0] + a2w[0]
    c[4] -= a1v[1] + a2w[1]
    c[5] -= a1v[2] + a2w[2]
    for i in range(6):
        c[i] = tau[i] - c[i]
    acc = _matvec(minv, c)
    # nu_c_dot for a current constant in NED: d/dt (R^T v_c) = -S(w) R^T v_c = v_c,b x w
    wa, wb, wc = x[10], x[11], x[12]
    vc0, vc1, vc2 = x[7] - u, x[8] - v, x[9] - w
    acc[0] += vc1 * wc - vc2 * wb
    acc[1] += vc2 * wa - vc0 * wc
    acc[2] += vc0 * wb - vc1 * wa
    dx = np.empty(13)
    for i in range(3):
        dx[i] = r[i, 0] * x[7] + r[i, 1] * x[8] + r[i, 2] * x[9]
    q0, q1, q2, q3 = x[3], x[4], x[5], x[6]
    dx[3] = 0.5 * (-q1 * wa - q2 * wb - q3 * wc)
    dx[4] = 0.5 * (q0 * wa - q3 * wb + q2 * wc)
    dx[5] = 0.5 * (q3 * wa + q0 * wb - q1 * wc)
    dx[6] = 0.5 * (-q2 * wa + q1 * wb + q0 * wc)
    for i in range(6):
        dx[7 + i] = acc[i]
    return dx


@njit(cache=True)
def _relative(x: np.ndarray, current_ned: np.ndarray) -> tuple:
    r = quat_to_rotation(x[3:7])
    nu_r = x[7:13].copy()
    c0, c1, c2 = current_ned[0], current_ned[1], current_ned[2]
    for i in range(3):  # R^T v_c
        nu_r[i] -= r[0, i] * c0 + r[1, i] * c1 + r[2, i] * c2
    return r, nu_r


@njit(cache=True)
def _normalise(x: np.ndarray) -> np.ndarray:
    y = x.copy()
    n = math.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
    for i in range(3, 7):
        y[i] /= n
    return y


def rk4_increment(f, t: float, x: np.ndarray, h: float, *args) -> np.ndarray:
    """x after one classical Runge-Kutta step of x_dot = f(t, x, *args) (no renormalisation)."""
    k1 = f(t, x, *args)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1, *args)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2, *args)
    k4 = f(t + h, x + h * k3, *args)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def initial_state(position: Sequence[float] = (0, 0, 0), euler: Sequence[float] = (0, 0, 0),
                  nu: Sequence[float] = (0, 0, 0, 0, 0, 0)) -> np.ndarray:
    x = np.zeros(STATE_SIZE)
    x[0:3] = position
    x[3:7] = euler_to_quat(float(euler[0]), float(euler[1]), float(euler[2]))
    x[7:13] = nu
    return x


class RigidBody:
    """M = M_RB + M_A, its inverse, and the equations of motion with contributors summed on the hub.

    ``r_g`` is the CG in the body frame (m) from the origin CO; ``i_g`` the
    inertia tensor about the CG (kg m^2); ``added_mass`` the 6x6 M_A (positive
    definite, i.e. minus the SNAME derivatives).
    """

    def __init__(self, mass: float, r_g: Sequence[float], i_g: np.ndarray, added_mass: np.ndarray) -> None:
        self.m = float(mass)
        self.r_g = np.asarray(r_g, dtype=float)
        self.i_g = np.asarray(i_g, dtype=float)
        self.m_rb = mass_matrix_rb(self.m, self.r_g, self.i_g)
        self.i_o = self.m_rb[3:6, 3:6].copy()
        self.m_a = np.asarray(added_mass, dtype=float)
        if self.m_a.shape != (6, 6) or not np.allclose(self.m_a, self.m_a.T):
            raise ValueError("the added-mass matrix must be a symmetric 6x6 matrix")
        self.M = self.m_rb + self.m_a
        if np.min(np.linalg.eigvalsh(self.M)) <= 0.0:
            raise ValueError("M = M_RB + M_A must be positive definite")
        self.M_inv = np.linalg.inv(self.M)
        self._packed = np.concatenate(([self.m], self.r_g, self.i_o.ravel()))

    def kinetic_energy(self, nu: np.ndarray) -> float:
        return 0.5 * float(nu @ self.M @ nu)

    def state(self, t: float, x: np.ndarray, env: Environment, internal: dict[str, float]) -> PlantState:
        current = env.current_ned(t)
        r, nu_r = _relative(x, current)
        return PlantState(t, x, r, nu_r, current, internal)

    def derivative(self, t: float, x: np.ndarray, inputs: dict[str, float], env: Environment,
                   contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        s = self.state(t, x, env, internal)
        tau = _ZERO6
        for c in contributors:
            tau = tau + c.force(s, inputs, env)
        return _derivative(self.M_inv, self.m_a, self._packed, x, s.R, s.nu_r, tau)

    def rk4(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float], env: Environment,
            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        """One classical Runge-Kutta step; the quaternion is renormalised after it."""
        return _normalise(rk4_increment(self.derivative, t, x, h, inputs, env, contributors, internal))

    def semi_implicit_euler(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float], env: Environment,
                            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        """Fossen's scheme: nu forward with the old state, then the pose with the new nu."""
        dx = self.derivative(t, x, inputs, env, contributors, internal)
        y = x.copy()
        y[7:13] = x[7:13] + h * dx[7:13]
        s = self.state(t, y, env, internal)
        y[0:3] = x[0:3] + h * (s.R @ y[7:10])
        y[3:7] = x[3:7] + h * quat_derivative(x[3:7], y[10:13])
        return _normalise(y)
