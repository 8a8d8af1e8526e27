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
    down = r[2, :]  # NED z expressed in the body frame: R^T e_z
    fw = weight * down
    fb = -buoyancy * down
    out = np.empty(6)
    out[0:3] = fw + fb
    out[3:6] = np.cross(r_g, fw) + np.cross(r_b, fb)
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
