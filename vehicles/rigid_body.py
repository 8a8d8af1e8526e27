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
from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np
from numba import njit

from .environment import Environment
from .kinematics import (coriolis_added_times, coriolis_rb_times, euler_to_quat, mass_matrix_rb, quat_derivative,
                         quat_to_euler, quat_to_rotation)

__all__ = ["RigidBody", "PlantState", "ForceContributor", "STATE_SIZE", "initial_state"]

STATE_SIZE = 13


@dataclass
class PlantState:
    """What a contributor or a sensor sees of the vehicle at one instant (read only)."""

    t: float
    x: np.ndarray  # the 13-vector
    R: np.ndarray  # body to NED
    nu_r: np.ndarray  # velocity relative to the water, body frame
    current_ned: np.ndarray  # (3,) m/s
    internal: dict[str, float] = field(default_factory=dict)  # actuator states, contact, ...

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
        raise NotImplementedError

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        return None

    def internal(self) -> dict[str, float]:
        return {}


@njit(cache=True)
def _accel(minv: np.ndarray, m: float, r_g: np.ndarray, i_o: np.ndarray, ma: np.ndarray,
           nu: np.ndarray, nu_r: np.ndarray, tau: np.ndarray) -> np.ndarray:
    c = coriolis_rb_times(m, r_g, i_o, nu_r) + coriolis_added_times(ma, nu_r)
    acc = minv @ (tau - c)
    # nu_c_dot for a current constant in NED: d/dt (R^T v_c) = -S(w) R^T v_c = v_c,b x w
    vc = nu[0:3] - nu_r[0:3]
    w = nu[3:6]
    acc[0] += vc[1] * w[2] - vc[2] * w[1]
    acc[1] += vc[2] * w[0] - vc[0] * w[2]
    acc[2] += vc[0] * w[1] - vc[1] * w[0]
    return acc


@njit(cache=True)
def _derivative(x: np.ndarray, r: np.ndarray, nu_dot: np.ndarray) -> np.ndarray:
    dx = np.empty(13)
    dx[0:3] = r @ x[7:10]
    dx[3:7] = quat_derivative(x[3:7], x[10:13])
    dx[7:13] = nu_dot
    return dx


@njit(cache=True)
def _relative(x: np.ndarray, current_ned: np.ndarray) -> tuple:
    r = quat_to_rotation(x[3:7])
    nu_r = x[7:13].copy()
    nu_r[0:3] -= r.T @ current_ned
    return r, nu_r


@njit(cache=True)
def _normalise(x: np.ndarray) -> np.ndarray:
    y = x.copy()
    n = math.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
    y[3:7] /= n
    return y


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

    def kinetic_energy(self, nu: np.ndarray) -> float:
        return 0.5 * float(nu @ self.M @ nu)

    def state(self, t: float, x: np.ndarray, env: Environment, internal: dict[str, float]) -> PlantState:
        current = env.current_ned(t)
        r, nu_r = _relative(x, current)
        return PlantState(t, x, r, nu_r, current, internal)

    def derivative(self, t: float, x: np.ndarray, inputs: dict[str, float], env: Environment,
                   contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        s = self.state(t, x, env, internal)
        tau = np.zeros(6)
        for c in contributors:
            tau += c.force(s, inputs, env)
        nu_dot = _accel(self.M_inv, self.m, self.r_g, self.i_o, self.m_a, x[7:13], s.nu_r, tau)
        return _derivative(x, s.R, nu_dot)

    def rk4(self, t: float, x: np.ndarray, h: float, inputs: dict[str, float], env: Environment,
            contributors: Sequence[ForceContributor], internal: dict[str, float]) -> np.ndarray:
        """One classical Runge-Kutta step; the quaternion is renormalised after it."""
        f = self.derivative
        k1 = f(t, x, inputs, env, contributors, internal)
        k2 = f(t + 0.5 * h, x + 0.5 * h * k1, inputs, env, contributors, internal)
        k3 = f(t + 0.5 * h, x + 0.5 * h * k2, inputs, env, contributors, internal)
        k4 = f(t + h, x + h * k3, inputs, env, contributors, internal)
        return _normalise(x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))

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
