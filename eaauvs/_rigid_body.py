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

The Runge-Kutta step is written once, here (:func:`rk4_stages`): the hub's
composed path runs it on the contributors in Python, and
:func:`eaauvs.kinematics.rk4_for` compiles it for a vehicle's fused
derivative. A body with such a fused path takes it only for the
contributors its kernel knows; for any other list it says so once
(:meth:`RigidBody.fast_path_declined`, a warning on the ``eaauvs.plant``
logger) and runs this composed path.

Importing this module loads no numba: the compiled kernels
(:mod:`eaauvs.kinematics`) are bound when the first body is built, or the
first initial state asked for, so ``from eaauvs import *`` stays light.
"""

from __future__ import annotations

import logging
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from ._environment import Environment

__all__ = ["RigidBody", "PlantState", "ForceContributor", "Contributor", "STATE_SIZE", "initial_state",
           "rk4_increment"]

STATE_SIZE = 13
_ZERO6 = np.zeros(6)
_log = logging.getLogger("eaauvs.plant")

# the compiled kernels of eaauvs.kinematics, bound by _bind_kernels() on first use (they load numba)
_derivative: Any = None
_relative: Any = None
_normalise: Any = None
_quat_derivative: Any = None


def _bind_kernels() -> None:
    global _derivative, _relative, _normalise, _quat_derivative
    if _derivative is None:
        from . import kinematics

        _relative, _normalise = kinematics.relative_velocity, kinematics.normalise_quaternion
        _quat_derivative = kinematics.quat_derivative
        _derivative = kinematics.hub_derivative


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
        from .kinematics import quat_to_euler

        return quat_to_euler(self.x[3:7])

    def eta(self) -> np.ndarray:
        from .kinematics import quat_to_euler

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


def rk4_stages(f: Callable[[np.ndarray, int, Any], np.ndarray]) -> Callable[[np.ndarray, float, Any], np.ndarray]:
    """The classical Runge-Kutta step of x_dot = f(x, stage, args): ``step(x, h, args)``, x after one step.

    ``stage`` is 0 at the step's start t, 1 at t + h/2 (the second and third evaluations), 2 at t + h.
    The one RK4 of the project: :func:`rk4_increment` runs it in Python, and
    :func:`eaauvs.kinematics.rk4_for` compiles it with numba for a vehicle's compiled derivative.
    """
    def step(x, h, args):
        k1 = f(x, 0, args)
        k2 = f(x + 0.5 * h * k1, 1, args)
        k3 = f(x + 0.5 * h * k2, 1, args)
        k4 = f(x + h * k3, 2, args)
        return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return step


_STAGE_FRACTION = (0.0, 0.5, 1.0)  # of the step h, at stages 0, 1, 2


def _at_stage(x: np.ndarray, stage: int, args: tuple) -> np.ndarray:
    f, t, h, rest = args
    return f(t + _STAGE_FRACTION[stage] * h, x, *rest)


_rk4_timed = rk4_stages(_at_stage)


def rk4_increment(f, t: float, x: np.ndarray, h: float, *args) -> np.ndarray:
    """x after one classical Runge-Kutta step of x_dot = f(t, x, *args) (no renormalisation)."""
    return _rk4_timed(x, h, (f, t, h, args))


def initial_state(position: Sequence[float] = (0, 0, 0), euler: Sequence[float] = (0, 0, 0),
                  nu: Sequence[float] = (0, 0, 0, 0, 0, 0)) -> np.ndarray:
    """The 13-state at ``position`` (NED, m) with ZYX ``euler`` angles (rad) and velocity ``nu`` (body frame)."""
    from .kinematics import euler_to_quat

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

    :class:`eaauvs.Plant` integrates it with :meth:`rk4` (or :meth:`semi_implicit_euler`), a step of
    ``integration_step`` at a time. A subclass may define ``integrate_tick(t, x, h, steps, inputs, env,
    contributors, internal)``: the state after a whole tick of ``steps`` RK4 steps, computed its own way (a
    compiled kernel), or None to have the plant run the steps; the contributors' ``advance`` is then its
    business.
    """

    def __init__(self, mass: float, r_g: Sequence[float], i_g: np.ndarray, added_mass: np.ndarray) -> None:
        from .kinematics import mass_matrix_rb

        _bind_kernels()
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
        self._declined: set[str] = set()

    def fast_path_declined(self, vehicle: str, contributor: Any = None, why: str = "") -> None:
        """Say once per body and reason, as a warning on the ``eaauvs.plant`` logger, that the ``vehicle``'s
        fused kernel does not apply: it does not know ``contributor``, or ``why``. The caller then runs the
        composed path (:meth:`rk4`)."""
        if contributor is not None:
            why = (f"its fused kernel does not know the contributor {getattr(contributor, 'name', '?')!r} "
                   f"({type(contributor).__name__})")
        said = self.__dict__.setdefault("_declined", set())
        if why not in said:
            said.add(why)
            _log.warning("%s: %s, so it runs the composed path (the same equations, contributor by contributor, "
                         "slower)", vehicle, why)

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
        return _derivative(self.M_inv, self.M, x, s.R, s.nu_r, tau)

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
        y[3:7] = x[3:7] + h * _quat_derivative(x[3:7], y[10:13])
        return _normalise(y)
