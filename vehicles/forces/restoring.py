"""Gravity and buoyancy with CG and CB offsets (seed 000, Figure 5; Fossen 2021, eq. 4.6).

W = m g acts at r_g, B = rho g volume acts at r_b, both along NED z. In the
body frame the restoring force is f = R^T (0, 0, W - B) and the moment
r_g x (R^T (0,0,W)) - r_b x (R^T (0,0,B)).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numba import njit

from ..environment import Environment
from ..rigid_body import Contributor, PlantState


@njit(cache=True)
def _restoring(r: np.ndarray, weight: float, buoyancy: float, r_g: np.ndarray, r_b: np.ndarray) -> np.ndarray:
    d0, d1, d2 = r[2, 0], r[2, 1], r[2, 2]  # NED z expressed in the body frame: R^T e_z
    w0, w1, w2 = weight * d0, weight * d1, weight * d2
    b0, b1, b2 = -buoyancy * d0, -buoyancy * d1, -buoyancy * d2
    g0, g1, g2 = r_g[0], r_g[1], r_g[2]
    c0, c1, c2 = r_b[0], r_b[1], r_b[2]
    out = np.empty(6)
    out[0], out[1], out[2] = w0 + b0, w1 + b1, w2 + b2
    # r_g x f_W + r_b x f_B, element by element (what np.cross computes, without its temporaries)
    out[3] = (g1 * w2 - g2 * w1) + (c1 * b2 - c2 * b1)
    out[4] = (g2 * w0 - g0 * w2) + (c2 * b0 - c0 * b2)
    out[5] = (g0 * w1 - g1 * w0) + (c0 * b1 - c1 * b0)
    return out


class Restoring(Contributor):
    """``mass`` (kg), ``volume`` (m^3, displaced), ``r_g``/``r_b`` (m, body frame).

    With ``volume=None`` the vehicle is neutrally buoyant in the environment's
    surface water (B = W).
    """

    name = "restoring"

    def __init__(self, mass: float, r_g: Sequence[float], r_b: Sequence[float], volume: float | None = None,
                 pressure_dependent: bool = False) -> None:
        self.mass = float(mass)
        self.volume = volume
        self.r_g = np.asarray(r_g, dtype=float)
        self.r_b = np.asarray(r_b, dtype=float)
        self.pressure_dependent = pressure_dependent

    def buoyancy(self, env: Environment, depth: float) -> float:
        if self.volume is None:
            return self.mass * env.g
        rho = env.density(depth) if self.pressure_dependent else env.rho
        return rho * env.g * self.volume

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return _restoring(state.R, self.mass * env.g, self.buoyancy(env, state.depth), self.r_g, self.r_b)
