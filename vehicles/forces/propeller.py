"""A screw propeller with open-water thrust and torque coefficients (seed 001, section 5.2, "Propellant").

    T = rho D^4 K_T(J0) |n| n,     Q = rho D^5 K_Q(J0) |n| n,
    J0 = Va / (n D),               Va = (1 - w) V0,

with n the shaft speed (rev/s), D the diameter (m), w the wake fraction
(the seed gives 0.1 to 0.4) and V0 the axial velocity of the water relative
to the propeller disc, u_r + (omega x r_p)_x. The seed prints its polynomials
with a typo (the Ct2 / Cq2 term appears twice, once with J0^3); we use the
cubic its table of four coefficients implies:

    K = C0 + C1 J + C2 J^2 + C3 J^3.

Range of validity: K_T of the seed's table falls to zero at J = 1.278 and
the cubic turns back up far beyond, which is unphysical. J0 is therefore
clipped to [0, J_MAX] with J_MAX = 1.278 (the root of K_T): past it the
propeller gives no thrust (it would windmill), and a negative J0 (the
vehicle moving against the thrust, or a crash stop) is treated as the
bollard condition J0 = 0. Reverse shaft speeds use the same curve mirrored
(T and Q change sign with |n| n), an assumption: the seed gives no reverse
data. At n = 0 the propeller gives neither thrust nor torque.

Sign convention: n > 0 turns the propeller clockwise seen from behind, i.e.
positively about the body x axis, and pushes the vehicle forward. The water
resists with the torque Q about +x on the propeller; the shaft passes it to
the hull, so the vehicle receives the roll moment K = -Q (Prestero 2001,
Table C.9: K_prop < 0 for forward thrust).

The commanded speed ``n_rpm`` (rev/min) reaches the shaft through a
first-order lag of time constant ``time_constant`` (s), advanced exactly
(exponential) once per integration step in :meth:`Propeller.advance`; the
shaft speed is reported as ``propeller_rpm``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState

from .lag import LaggedActuator, lag_step_py

__all__ = ["Propeller", "CT", "CQ", "J_MAX", "propeller_kernel", "thrust_torque"]

# Seed 001, Table 1: K_T and K_Q coefficients, i = 0..3
CT = np.array((0.50539, -0.088971, -0.29960, 0.046836))
CQ = np.array((0.090271, -0.013470, -0.023529, -0.0020050))
# Root of K_T(J) = 0 in (0, 2): the end of the table's physical range
J_MAX = float(min(r.real for r in np.roots(CT[::-1]) if abs(r.imag) < 1e-12 and 0.0 < r.real < 2.0))
RPM_TO_RPS = 1.0 / 60.0


@njit(cache=True)
def thrust_torque(v0: float, n_rps: float, rho: float, diameter: float, wake: float, j_max: float,
                  ct: np.ndarray, cq: np.ndarray) -> tuple:
    """(T, Q) in N and N m for the axial inflow ``v0`` (m/s) and shaft speed ``n_rps`` (rev/s)."""
    if n_rps == 0.0:
        return 0.0, 0.0
    j = (1.0 - wake) * v0 / (n_rps * diameter)
    j = 0.0 if j < 0.0 else (j_max if j > j_max else j)
    kt = ct[0] + j * (ct[1] + j * (ct[2] + j * ct[3]))
    kq = cq[0] + j * (cq[1] + j * (cq[2] + j * cq[3]))
    nn = abs(n_rps) * n_rps
    d2 = diameter * diameter
    return rho * d2 * d2 * kt * nn, rho * d2 * d2 * diameter * kq * nn


@njit(cache=True)
def propeller_kernel(nu_r: np.ndarray, n_rps: float, rho: float, diameter: float, wake: float, j_max: float,
                     ct: np.ndarray, cq: np.ndarray, position: np.ndarray, roll_sign: float) -> np.ndarray:
    """Body-frame generalised force of the propeller at ``position`` (m), thrust along +x.

    ``roll_sign`` is 1 to apply the reaction K = -Q on the hull, 0 to leave it out.
    """
    v0 = nu_r[0] + nu_r[4] * position[2] - nu_r[5] * position[1]  # axial velocity at the disc
    t, q = thrust_torque(v0, n_rps, rho, diameter, wake, j_max, ct, cq)
    out = np.zeros(6)
    out[0] = t
    out[3] = -roll_sign * q
    out[4] = position[2] * t  # r_p x (T, 0, 0)
    out[5] = -position[1] * t
    return out


class Propeller(LaggedActuator, Contributor):
    """A propeller on the body x axis direction at ``position`` (m, body frame).

    ``diameter`` (m), ``wake_fraction`` w (-), ``time_constant`` of the shaft
    lag (s), ``roll_reaction``: apply K = -Q to the hull. The command is read
    from ``inputs[input_name]`` (rev/min).
    """

    name = "propeller"

    def __init__(self, diameter: float, wake_fraction: float = 0.2, position: Sequence[float] = (0.0, 0.0, 0.0),
                 time_constant: float = 1.0, roll_reaction: bool = True, input_name: str = "n_rpm",
                 ct: Sequence[float] = tuple(CT), cq: Sequence[float] = tuple(CQ), j_max: float = J_MAX) -> None:
        if diameter <= 0.0 or not 0.0 <= wake_fraction < 1.0 or time_constant < 0.0:
            raise ValueError("propeller: diameter > 0, 0 <= wake_fraction < 1 and time_constant >= 0 required")
        self.diameter = float(diameter)
        self.wake = float(wake_fraction)
        self.position = np.asarray(position, dtype=float)
        self.time_constant = float(time_constant)
        self.roll_sign = 1.0 if roll_reaction else 0.0
        self.input_name = input_name
        self.ct = np.asarray(ct, dtype=float)
        self.cq = np.asarray(cq, dtype=float)
        self.j_max = float(j_max)
        self.n_rpm = 0.0  # the shaft speed, internal state

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return propeller_kernel(state.nu_r, self.n_rpm * RPM_TO_RPS, env.rho, self.diameter, self.wake, self.j_max,
                                self.ct, self.cq, self.position, self.roll_sign)

    def thrust_torque(self, v0: float, n_rpm: float, rho: float) -> tuple[float, float]:
        """(T, Q) for an axial inflow ``v0`` (m/s) at ``n_rpm``: the same law as :meth:`force`."""
        return thrust_torque(float(v0), float(n_rpm) * RPM_TO_RPS, float(rho), self.diameter, self.wake,
                             self.j_max, self.ct, self.cq)

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        self.n_rpm = lag_step_py(self.n_rpm, float(inputs.get(self.input_name, 0.0)), self.lag_factor(dt))

    def internal(self) -> dict[str, float]:
        return {"propeller_rpm": self.n_rpm}
