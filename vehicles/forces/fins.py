"""Control surfaces: lift and drag of a fin (or a pair) from seed 001, section 5.2, "Moving surfaces".

Coefficients of one surface in its own axes (normal and chordwise), with
lambda_e = 2 b / c the effective aspect ratio of a fin of span b and chord c
mounted on the hull (the hull doubles it), e/c its relative thickness and
gamma its sweep:

    Cz_alpha = 2 pi lambda_e [1 - 3 (e/c)^2] / (sqrt(lambda_e^2 / cos^2 gamma + 2) cos gamma + 2.6)
    Cz = Cz_alpha (epsilon + delta)                      normal force
    Cx = Cx0 + 0.7 lambda_e (epsilon + delta)^2          chordwise force (drag)

The seed prints Cx_s = 0.01 - 0.7 lambda_e (epsilon + delta)^2, a negative
drag (a thrust) beyond a few degrees; we read the minus as a sign typo:
0.7 lambda_e alpha^2 is the low-aspect-ratio induced drag (Cz_alpha^2
alpha^2 / (pi lambda_e) with Cz_alpha ~ pi lambda_e / 2 gives pi/4
lambda_e alpha^2). Cx0 = 0.01 is the seed's.

Resolution (the seed's X_uGouv, Z_uGouv, M_uGouv, generalised). A surface
has a hinge at r_h (body frame), a lift normal n (the direction of its
positive normal force at zero deflection: -z for a stern plane, +y for a
rudder) and a chord running aft along -x. Deflected by delta about its
span axis, its normal and aft chord directions are

    n_d = cos(delta) n - sin(delta) e_x,     t_d = -(cos(delta) e_x + sin(delta) n),

and the force is F = 1/2 rho S V0^2 (Cz n_d + Cx t_d), which for a stern
plane (n = -z) is exactly the seed's X_uGouv = -1/2 rho S V0^2 (Cz sin
delta + Cx cos delta), Z_uGouv = -1/2 rho S V0^2 (Cz cos delta - Cx sin
delta). The force acts at the centre of pressure r_cp = r_h + 0.2 c t_d (the
seed's 0.2 C_s from the leading edge, taken at the hinge), and the moment
about the origin is r_cp x F. For a stern plane this is the seed's M_uGouv
with its "d_a sin delta" read as the lever d_a of the hinge (the seed's
printed form is not the moment of F about any point).

Local flow: the fin moves through the water at v_f = v_r + omega x r_cp;
V0^2 = (v_f . e_x)^2 + (v_f . n)^2 is the flow speed in the fin's plane
(the spanwise component produces no force), and the incidence is
epsilon = atan2(-(v_f . n), |v_f . e_x|): positive when the water meets the
surface so as to push it along n. In reverse flow (v_f . e_x < 0) the
chordwise drag is turned to oppose the motion; the normal force law is kept
(it still opposes the crossflow at delta = 0).

Signs (SNAME, as Prestero 2001, Table C.10): a positive stern-plane angle
(trailing edge down) lifts the tail (Z < 0) and pitches the nose down
(M < 0); a positive rudder angle (trailing edge to port) pushes the tail to
starboard (Y > 0) and turns the bow to port (N < 0).

The deflection follows the command, clipped to +-``max_deflection``, through
a first-order servo lag (``time_constant``), advanced exactly once per
integration step; it is reported as ``<name>_rad``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState

from .lag import LaggedActuator, lag_step_py

__all__ = ["Fin", "fin_kernel", "lift_slope", "CX0", "INDUCED_DRAG", "CP_CHORD_FRACTION", "N_COEF"]

CX0 = 0.01  # seed 001, Cx_s at zero incidence
INDUCED_DRAG = 0.7  # seed 001, Cx_s = Cx0 + 0.7 lambda_e alpha^2
CP_CHORD_FRACTION = 0.2  # seed 001, centre of pressure 0.2 C_s behind the leading edge
N_COEF = 5  # per-surface coefficients: area, Cz_alpha, Cx0, Cx_alpha2, cp offset


def lift_slope(aspect_ratio_effective: float, thickness_ratio: float, sweep: float = 0.0) -> float:
    """Seed 001's Cz_s per rad of incidence, for lambda_e, e/c and the sweep gamma (rad)."""
    lam, c = aspect_ratio_effective, math.cos(sweep)
    return (2.0 * math.pi * lam * (1.0 - 3.0 * thickness_ratio ** 2)
            / (math.sqrt(lam * lam / (c * c) + 2.0) * c + 2.6))


@njit(cache=True)
def fin_kernel(nu_r: np.ndarray, rho: float, delta: np.ndarray, hinge: np.ndarray, normal: np.ndarray,
               coef: np.ndarray) -> np.ndarray:
    """Sum of the body-frame generalised forces of k surfaces.

    ``delta`` (k,) rad; ``hinge`` (k, 3) m; ``normal`` (k, 3) unit; ``coef`` (k, 5):
    area (m^2), Cz_alpha (1/rad), Cx0, Cx per rad^2, centre-of-pressure offset aft of the hinge (m).
    """
    out = np.zeros(6)
    vx, vy, vz = nu_r[0], nu_r[1], nu_r[2]
    p, q, r = nu_r[3], nu_r[4], nu_r[5]
    for i in range(delta.shape[0]):
        cd, sd = math.cos(delta[i]), math.sin(delta[i])
        nx, ny, nz = normal[i, 0], normal[i, 1], normal[i, 2]
        ndx, ndy, ndz = cd * nx - sd, cd * ny, cd * nz  # deflected normal
        tdx, tdy, tdz = -(cd + sd * nx), -sd * ny, -sd * nz  # deflected chord, aft
        off = coef[i, 4]
        rx, ry, rz = hinge[i, 0] + off * tdx, hinge[i, 1] + off * tdy, hinge[i, 2] + off * tdz
        fx = vx + q * rz - r * ry  # v_f = v_r + omega x r_cp
        fy = vy + r * rx - p * rz
        fz = vz + p * ry - q * rx
        wn = fx * nx + fy * ny + fz * nz
        v2 = fx * fx + wn * wn
        if v2 == 0.0:
            continue
        a = math.atan2(-wn, abs(fx)) + delta[i]
        cz = coef[i, 1] * a
        cx = coef[i, 2] + coef[i, 3] * a * a
        if fx < 0.0:
            cx = -cx
        qs = 0.5 * rho * coef[i, 0] * v2
        gx = qs * (cz * ndx + cx * tdx)
        gy = qs * (cz * ndy + cx * tdy)
        gz = qs * (cz * ndz + cx * tdz)
        out[0] += gx
        out[1] += gy
        out[2] += gz
        out[3] += ry * gz - rz * gy
        out[4] += rz * gx - rx * gz
        out[5] += rx * gy - ry * gx
    return out


class Fin(LaggedActuator, Contributor):
    """One control surface or a set deflected together (a pair of stern planes, upper and lower rudders).

    ``hinges``: (k, 3) hinge points (m, body frame, mid-span); ``normal``: the
    lift normal at zero deflection (shared by the set). ``area`` (m^2) and
    ``span`` (m) of each surface; ``thickness_ratio`` e/c; ``sweep`` (rad);
    ``max_deflection`` (rad); ``time_constant`` of the servo (s). The
    command is ``inputs[input_name]`` (rad); the state is reported as
    ``<name>_rad``.
    """

    def __init__(self, name: str, input_name: str, hinges: Sequence[Sequence[float]], normal: Sequence[float],
                 area: float, span: float, thickness_ratio: float = 0.12, sweep: float = 0.0,
                 max_deflection: float = math.radians(15.0), time_constant: float = 0.2, cx0: float = CX0,
                 induced_drag: float = INDUCED_DRAG, cp_chord_fraction: float = CP_CHORD_FRACTION) -> None:
        if area <= 0.0 or span <= 0.0 or max_deflection <= 0.0 or time_constant < 0.0:
            raise ValueError(f"fin {name!r}: area, span and max_deflection must be > 0, time_constant >= 0")
        n = np.asarray(normal, dtype=float)
        if abs(n[0]) > 1e-12 or abs(np.linalg.norm(n) - 1.0) > 1e-12:
            raise ValueError(f"fin {name!r}: the lift normal must be a unit vector across the body x axis")
        self.name = name
        self.input_name = input_name
        self.hinge = np.atleast_2d(np.asarray(hinges, dtype=float)).copy()
        k = self.hinge.shape[0]
        self.normal = np.tile(n, (k, 1))
        self.chord = area / span
        self.aspect_ratio_effective = 2.0 * span / self.chord  # lambda_e = 2 b / c
        self.cz_alpha = lift_slope(self.aspect_ratio_effective, thickness_ratio, sweep)
        one = np.array((area, self.cz_alpha, cx0, induced_drag * self.aspect_ratio_effective,
                        cp_chord_fraction * self.chord))
        self.coef = np.tile(one, (k, 1))
        self.max_deflection = float(max_deflection)
        self.time_constant = float(time_constant)
        self.delta = 0.0  # servo angle, internal state (rad)
        self._delta = np.zeros(k)
        self._key = f"{name}_rad"

    @property
    def surfaces(self) -> int:
        return self.hinge.shape[0]

    def set_deflection(self, delta: float) -> None:
        """Put the servo at ``delta`` (rad, clipped): for tests and initial conditions."""
        self.delta = min(self.max_deflection, max(-self.max_deflection, float(delta)))
        self._delta[:] = self.delta

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return fin_kernel(state.nu_r, env.rho, self._delta, self.hinge, self.normal, self.coef)

    def advance(self, dt: float, state: PlantState, inputs: dict[str, float], env: Environment) -> None:
        """One integration step of the servo; ``state`` is not read (the torpedo's fused tick passes None)."""
        lim = self.max_deflection
        cmd = min(lim, max(-lim, float(inputs.get(self.input_name, 0.0))))
        self.delta = lag_step_py(self.delta, cmd, self.lag_factor(dt))
        self._delta[:] = self.delta

    def internal(self) -> dict[str, float]:
        return {self._key: self.delta}
