"""REMUS 100 hull hydrodynamics after Fossen: fading linear damping, hull lift/drag, cross-flow drag.

The models of Fossen's PythonVehicleSimulator (``vehicles/remus100.py`` and
``lib/gnc.py``: ``forceLiftDrag``, ``crossFlowDrag``; Fossen 2021, ch. 14),
written from the facts in ``shared/reference/remus100-fossen.md``. All act
on the velocity relative to the water ``nu_r`` and use the environment's
density.

- :class:`FadingLinearDamping`: ``tau = -D(U_r) nu_r`` with a diagonal ``D``
  whose surge and sway terms are multiplied by ``exp(-k U_r)``, ``U_r =
  |nu_r[0:3]|`` (k = 3 s/m in the reference): the linear terms vanish at
  speed, where the quadratic hull drag and lift dominate. The shared
  :class:`~vehicles.forces.Damping` has constant matrices, so it cannot say this.
- :class:`HullLiftDrag`: the hull as a low-aspect-ratio wing at the angle of
  attack ``alpha = atan2(w_r, u_r)``; lift and drag rotated from flow to body
  axes; no moment.
- :class:`CrossFlowDrag`: Hoerner's 2-D cross-flow drag on ``n`` strips
  (``n + 1`` stations from -L/2 to +L/2 inclusive, as in the reference).
- :class:`ZeroedMunkTerms`: see its docstring; it makes the hub's general
  C_A equal to the reference's C_A, whose Munk entries are set to zero.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState

__all__ = ["FadingLinearDamping", "HullLiftDrag", "CrossFlowDrag", "ZeroedMunkTerms", "fading_linear_damping",
           "hull_lift_drag", "cross_flow_drag", "zeroed_munk_terms", "MUNK_ENTRIES"]

# The C_A entries (0-based row, column) the reference sets to zero (facts file, "Coriolis").
MUNK_ENTRIES = ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5))


@njit(cache=True)
def fading_linear_damping(nu_r: np.ndarray, d_diag: np.ndarray, fade_s_per_m: float) -> np.ndarray:
    """-D(U_r) nu_r, with D = diag(d) and D11, D22 times exp(-fade U_r)."""
    u_r = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
    f = math.exp(-fade_s_per_m * u_r)
    tau = np.empty(6)
    tau[0] = -(d_diag[0] * f) * nu_r[0]
    tau[1] = -(d_diag[1] * f) * nu_r[1]
    for i in range(2, 6):
        tau[i] = -d_diag[i] * nu_r[i]
    return tau


@njit(cache=True)
def hull_lift_drag(nu_r: np.ndarray, rho: float, area_m2: float, cd_0: float, cl_alpha: float,
                   aspect_ratio: float, oswald: float) -> np.ndarray:
    """Hull lift and drag in the body frame: CL = CL_alpha alpha, CD = CD_0 + CL^2 / (pi e AR)."""
    alpha = math.atan2(nu_r[2], nu_r[0])
    u_r2 = nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2
    cl = cl_alpha * alpha
    cd = cd_0 + cl * cl / (math.pi * oswald * aspect_ratio)
    f_drag = 0.5 * rho * u_r2 * area_m2 * cd
    f_lift = 0.5 * rho * u_r2 * area_m2 * cl
    ca, sa = math.cos(alpha), math.sin(alpha)
    tau = np.zeros(6)
    tau[0] = ca * (-f_drag) - sa * (-f_lift)
    tau[2] = sa * (-f_drag) + ca * (-f_lift)
    return tau


@njit(cache=True)
def cross_flow_drag(nu_r: np.ndarray, rho: float, length_m: float, diameter_m: float, cd_2d: float,
                    n_strips: int) -> np.ndarray:
    """Sway force and yaw moment of the cross flow v_r + x r over the strips."""
    dx = length_m / n_strips
    v_r, r = nu_r[1], nu_r[5]
    y_h = 0.0
    n_h = 0.0
    for i in range(n_strips + 1):
        x = -0.5 * length_m + i * dx
        vx = v_r + x * r
        f = 0.5 * rho * diameter_m * cd_2d * abs(vx) * vx * dx
        y_h -= f
        n_h -= x * f
    tau = np.zeros(6)
    tau[1] = y_h
    tau[5] = n_h
    return tau


@njit(cache=True)
def zeroed_munk_terms(nu_r: np.ndarray, ma: np.ndarray) -> np.ndarray:
    """sum_j C_A[i, j] nu_r[j] over the MUNK_ENTRIES only, with C_A(nu_r) in the hub's form (Fossen eq. 6.43).

    C_A[0:3, 3:6] = C_A[3:6, 0:3] = -S(a1), a1 = A11 v + A12 w; the eight entries are
    C_A[0,4] = a1_3, C_A[0,5] = -a1_2, C_A[1,5] = a1_1, C_A[2,4] = -a1_1,
    C_A[4,0] = -a1_3, C_A[4,2] = a1_1, C_A[5,0] = a1_2, C_A[5,1] = -a1_1.
    """
    a1 = np.zeros(3)
    for i in range(3):
        for j in range(6):
            a1[i] += ma[i, j] * nu_r[j]
    u, v, w, q, r = nu_r[0], nu_r[1], nu_r[2], nu_r[4], nu_r[5]
    tau = np.zeros(6)
    tau[0] = a1[2] * q - a1[1] * r
    tau[1] = a1[0] * r
    tau[2] = -a1[0] * q
    tau[4] = -a1[2] * u + a1[0] * w  # Munk moment in pitch, (A11 - A33) u w for a diagonal A
    tau[5] = a1[1] * u - a1[0] * v  # Munk moment in yaw, (A22 - A11) u v
    return tau


class FadingLinearDamping(Contributor):
    """``d``: the 6 diagonal terms of D (N s/m, N m s/rad); ``fade_s_per_m``: k of exp(-k U_r) on D11, D22."""

    name = "linear_damping"

    def __init__(self, d: Sequence[float], fade_s_per_m: float) -> None:
        self.d = np.asarray(d, dtype=float)
        if self.d.shape != (6,) or np.any(self.d < 0):
            raise ValueError("the linear damping takes 6 diagonal terms, each >= 0")
        self.fade = float(fade_s_per_m)

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return fading_linear_damping(state.nu_r, self.d, self.fade)


class HullLiftDrag(Contributor):
    """``area_m2`` S, ``cd_0`` parasitic drag on S, ``cl_alpha`` per rad, ``aspect_ratio``, ``oswald`` e."""

    name = "hull_lift_drag"

    def __init__(self, area_m2: float, cd_0: float, cl_alpha: float, aspect_ratio: float, oswald: float) -> None:
        self.area, self.cd_0, self.cl_alpha = float(area_m2), float(cd_0), float(cl_alpha)
        self.aspect_ratio, self.oswald = float(aspect_ratio), float(oswald)

    def coefficients(self) -> np.ndarray:
        return np.array((self.area, self.cd_0, self.cl_alpha, self.aspect_ratio, self.oswald))

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return hull_lift_drag(state.nu_r, env.rho, self.area, self.cd_0, self.cl_alpha, self.aspect_ratio,
                              self.oswald)


class CrossFlowDrag(Contributor):
    """Strip theory over ``length_m`` with the draft ``diameter_m`` and Hoerner's 2-D coefficient ``cd_2d``."""

    name = "cross_flow_drag"

    def __init__(self, length_m: float, diameter_m: float, cd_2d: float, n_strips: int = 20) -> None:
        if n_strips < 1:
            raise ValueError("the cross-flow drag needs at least one strip")
        self.length, self.diameter, self.cd_2d, self.n_strips = float(length_m), float(diameter_m), float(cd_2d), \
            int(n_strips)

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return cross_flow_drag(state.nu_r, env.rho, self.length, self.diameter, self.cd_2d, self.n_strips)


class ZeroedMunkTerms(Contributor):
    """Cancels, in the hub's C_A(nu_r) nu_r, the eight entries that Fossen's REMUS 100 sets to zero.

    Why a contributor and not a hub with another C_A: the hub subtracts the
    general C_A(nu_r) nu_r of Fossen eq. 6.43 (a property of any rigid body in
    an ideal fluid). The reference zeroes C_A[4,0], C_A[0,4], C_A[4,2],
    C_A[2,4], C_A[5,0], C_A[0,5], C_A[5,1], C_A[1,5] (the Munk moments in
    pitch and yaw and their force partners), because without quadratic
    rotational damping the Munk moment destabilises the model. Adding back
    exactly those entries times nu_r as a force gives the hub

        tau + (C_A - C_A,ref) nu_r - C_RB nu_r - C_A nu_r = tau - C_RB nu_r - C_A,ref nu_r,

    the reference's equation, while the hub, its steppers and every other
    vehicle keep the general C_A. As a contributor the modelling choice is
    visible (in the force list, the force balance and the truth), and a
    vehicle that wants the Munk moments drops it (``keep_munk_terms``).
    """

    name = "zeroed_munk_terms"

    def __init__(self, added_mass: np.ndarray) -> None:
        self.ma = np.ascontiguousarray(added_mass, dtype=float)
        if self.ma.shape != (6, 6):
            raise ValueError("the added-mass matrix must be 6x6")

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return zeroed_munk_terms(state.nu_r, self.ma)
