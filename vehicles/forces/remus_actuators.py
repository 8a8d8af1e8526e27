"""REMUS 100 actuators after Fossen: rudder and stern planes, and a propeller linear in J.

These are the models of Fossen's PythonVehicleSimulator ``vehicles/remus100.py``
(Fossen 2021, *Handbook of Marine Craft Hydrodynamics and Motion Control*,
2nd ed., ch. 14), written from the facts in
``shared/reference/remus100-fossen.md``.

Each actuator is a first-order lag ``a_dot = (a_cmd - sat(a)) / T`` whose
*state* is saturated, ``sat(a) = clip(a, -limit, limit)``, before it is used
(here, in the force kernels) and before it is integrated (by the vehicle's
body, which owns the lag states; see :class:`Lag`). The lag states are not
held by these contributors: they are continuous states of the plant, so that
an RK4 step integrates them with the rigid body in every stage, as the
continuous-time model demands. A contributor declares its lags; the body
appends them to the state vector and tells the contributor where (``offset``).

Forces, body frame, at the CO (facts file, "Fins" and "Propeller"):

- fins: ``U_rh^2 = u_r^2 + v_r^2``, ``U_rv^2 = u_r^2 + w_r^2``;
  ``Y_r = -1/2 rho U_rh^2 A_r CL_delta_r delta_r``,
  ``Z_s = -1/2 rho U_rv^2 A_s CL_delta_s delta_s``, the fin drags
  ``X_r = Y_r delta_r`` and ``X_s = Z_s delta_s``, moments ``M = -x_s Z_s``,
  ``N = x_r Y_r``;
- propeller: ``n`` in rev/s, ``Va = (Va/U) U`` with ``U = |nu[0:3]|`` over
  ground, ``J = Va / (n D)``; for ``n > 0`` ``KT = KT_0 + (KT_max - KT_0) J /
  J_max`` (and KQ likewise), for ``n <= 0`` ``KT = KT_0``;
  ``X = (1 - t) rho D^4 KT |n| n``, ``K = s_K rho D^5 KQ |n| n`` with the
  reference's roll-torque calibration ``s_K = 1/10``. The products with
  ``|n| n`` are expanded so that ``n -> 0`` needs no division by ``n``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState

__all__ = ["Lag", "LaggedContributor", "RemusFins", "RemusPropeller", "fin_forces", "propeller_force", "lag_rates", "saturate"]

SECONDS_PER_MINUTE = 60.0


@dataclass(frozen=True)
class Lag:
    """One first-order actuator lag: the command (and state) ``name``, ``time_constant_s``, ``|a| <= limit``."""

    name: str
    time_constant_s: float
    limit: float


@njit(cache=True)
def saturate(a: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """clip(a, -limit, limit), elementwise; a new array."""
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = min(limit[i], max(-limit[i], a[i]))
    return out


@njit(cache=True)
def lag_rates(a: np.ndarray, cmd: np.ndarray, limit: np.ndarray, time_constant: np.ndarray) -> np.ndarray:
    """a_dot = (a_cmd - sat(a)) / T, with the state saturated before use."""
    return (cmd - saturate(a, limit)) / time_constant


@njit(cache=True)
def fin_forces(nu_r: np.ndarray, rho: float, delta_r: float, delta_s: float, limit_r: float, limit_s: float,
               area_r: float, area_s: float, cl_delta_r: float, cl_delta_s: float, x_r: float,
               x_s: float) -> np.ndarray:
    """Rudder (``delta_r``) and stern-plane (``delta_s``) forces, rad, saturated before use."""
    dr = min(limit_r, max(-limit_r, delta_r))
    ds = min(limit_s, max(-limit_s, delta_s))
    u, v, w = nu_r[0], nu_r[1], nu_r[2]
    u_rh2 = u * u + v * v
    u_rv2 = u * u + w * w
    x_rudder = -0.5 * rho * u_rh2 * area_r * cl_delta_r * dr * dr  # rudder drag
    x_stern = -0.5 * rho * u_rv2 * area_s * cl_delta_s * ds * ds  # stern-plane drag
    y_r = -0.5 * rho * u_rh2 * area_r * cl_delta_r * dr  # rudder sway force
    z_s = -0.5 * rho * u_rv2 * area_s * cl_delta_s * ds  # stern-plane heave force
    tau = np.zeros(6)
    tau[0] = x_rudder + x_stern
    tau[1] = y_r
    tau[2] = z_s
    tau[4] = -x_s * z_s
    tau[5] = x_r * y_r
    return tau


@njit(cache=True)
def propeller_force(v_ground: np.ndarray, rho: float, n_rpm: float, limit_rpm: float, diameter: float,
                    thrust_deduction: float, va_over_u: float, kt_0: float, kq_0: float, kt_max: float,
                    kq_max: float, j_max: float, roll_torque_scale: float) -> np.ndarray:
    """Thrust (with deduction) and the roll torque of a propeller at ``n_rpm`` (saturated before use).

    ``v_ground`` is the linear velocity over ground, body frame (Fossen uses U, not U_r, for Va).
    """
    n = min(limit_rpm, max(-limit_rpm, n_rpm)) / SECONDS_PER_MINUTE  # rev/s
    speed = math.sqrt(v_ground[0] ** 2 + v_ground[1] ** 2 + v_ground[2] ** 2)
    va = va_over_u * speed
    d4 = diameter ** 4
    d5 = diameter ** 5
    if n > 0.0:  # forward: KT(J) |n| n = KT_0 |n| n + (KT_max - KT_0) / J_max (Va / D) |n|
        thrust = rho * d4 * (kt_0 * abs(n) * n + (kt_max - kt_0) / j_max * (va / diameter) * abs(n))
        torque = rho * d5 * (kq_0 * abs(n) * n + (kq_max - kq_0) / j_max * (va / diameter) * abs(n))
    else:  # reverse (braking): the bollard coefficients only
        thrust = rho * d4 * kt_0 * abs(n) * n
        torque = rho * d5 * kq_0 * abs(n) * n
    tau = np.zeros(6)
    tau[0] = (1.0 - thrust_deduction) * thrust
    tau[3] = roll_torque_scale * torque
    return tau


class LaggedContributor(Contributor):
    """A contributor whose inputs pass through first-order lags held in the plant state.

    ``offset`` is the index of its first lag state in the state vector; the
    body that owns the lag states sets it (``bind``).
    """

    lags: tuple[Lag, ...] = ()
    offset: int = -1

    def bind(self, offset: int) -> None:
        self.offset = offset

    def _states(self, state: PlantState) -> np.ndarray:
        if self.offset < 0:
            raise RuntimeError(f"the {self.name} contributor's lag states are not bound to a body")
        return state.x[self.offset:self.offset + len(self.lags)]


class RemusFins(LaggedContributor):
    """Rudder and stern planes (two fins each), commands ``rudder_rad`` and ``stern_plane_rad``."""

    name = "fins"

    def __init__(self, area_r_m2: float, area_s_m2: float, cl_delta_r: float, cl_delta_s: float, x_r_m: float,
                 x_s_m: float, limit_rad: float, time_constant_s: float) -> None:
        self.area_r, self.area_s = float(area_r_m2), float(area_s_m2)
        self.cl_delta_r, self.cl_delta_s = float(cl_delta_r), float(cl_delta_s)
        self.x_r, self.x_s = float(x_r_m), float(x_s_m)
        self.limit = float(limit_rad)
        self.lags = (Lag("rudder_rad", time_constant_s, self.limit), Lag("stern_plane_rad", time_constant_s,
                                                                          self.limit))

    def coefficients(self) -> np.ndarray:
        """The kernel's parameters after (nu_r, rho, delta_r, delta_s), in order."""
        return np.array((self.limit, self.limit, self.area_r, self.area_s, self.cl_delta_r, self.cl_delta_s,
                         self.x_r, self.x_s))

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        a = self._states(state)
        return fin_forces(state.nu_r, env.rho, a[0], a[1], self.limit, self.limit, self.area_r, self.area_s,
                          self.cl_delta_r, self.cl_delta_s, self.x_r, self.x_s)


class RemusPropeller(LaggedContributor):
    """Single screw, Wageningen B-series fit linear in J; command ``n_rpm``."""

    name = "propeller"

    def __init__(self, diameter_m: float, thrust_deduction: float, va_over_u: float, kt_0: float, kq_0: float,
                 kt_max: float, kq_max: float, j_max: float, roll_torque_scale: float, limit_rpm: float,
                 time_constant_s: float) -> None:
        self.diameter = float(diameter_m)
        self.thrust_deduction = float(thrust_deduction)
        self.va_over_u = float(va_over_u)
        self.kt_0, self.kq_0, self.kt_max, self.kq_max = float(kt_0), float(kq_0), float(kt_max), float(kq_max)
        self.j_max = float(j_max)
        self.roll_torque_scale = float(roll_torque_scale)
        self.limit = float(limit_rpm)
        self.lags = (Lag("n_rpm", time_constant_s, self.limit),)

    def coefficients(self) -> np.ndarray:
        """The kernel's parameters after (v_ground, rho, n_rpm), in order."""
        return np.array((self.limit, self.diameter, self.thrust_deduction, self.va_over_u, self.kt_0, self.kq_0,
                         self.kt_max, self.kq_max, self.j_max, self.roll_torque_scale))

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        a = self._states(state)
        return propeller_force(state.x[7:10], env.rho, a[0], self.limit, self.diameter, self.thrust_deduction,
                               self.va_over_u, self.kt_0, self.kq_0, self.kt_max, self.kq_max, self.j_max,
                               self.roll_torque_scale)
