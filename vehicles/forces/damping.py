"""Hydrodynamic damping: linear plus quadratic, D(nu_r) nu_r = (D_p + D_t(nu_r)) nu_r.

Seed 001 calls D_p the lift matrix and D_t the drag matrix. Here both are
positive, and the force is tau = -(D_p nu_r + D_t |nu_r| nu_r) on the relative
velocity (Fossen 2021, eq. 6.59 with diagonal quadratic drag).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState


@njit(cache=True)
def damping_add(d_lin: np.ndarray, d_quad: np.ndarray, nu_r: np.ndarray, tau: np.ndarray) -> None:
    """tau += -(D_l nu_r) - D_q |nu_r| nu_r, component by component (a fused kernel's sum, without a temporary)."""
    for i in range(6):  # D_l nu summed left to right (no BLAS call)
        s = 0.0
        for j in range(6):
            s += d_lin[i, j] * nu_r[j]
        tau[i] += -s - d_quad[i] * abs(nu_r[i]) * nu_r[i]


@njit(cache=True)
def _damping(d_lin: np.ndarray, d_quad: np.ndarray, nu_r: np.ndarray) -> np.ndarray:
    """:meth:`Damping.force`: -(D_l nu_r) - D_q |nu_r| nu_r."""
    out = np.zeros(6)
    damping_add(d_lin, d_quad, nu_r, out)
    return out


class Damping(Contributor):
    """``linear``: a 6x6 matrix (or 6 diagonal terms), N s/m and N m s/rad;
    ``quadratic``: 6 diagonal terms, N s^2/m^2 and N m s^2/rad^2."""

    name = "damping"

    def __init__(self, linear: Sequence[float] | np.ndarray, quadratic: Sequence[float]) -> None:
        lin = np.asarray(linear, dtype=float)
        self.d_lin = np.diag(lin) if lin.ndim == 1 else lin
        self.d_quad = np.asarray(quadratic, dtype=float)
        if self.d_lin.shape != (6, 6) or self.d_quad.shape != (6,):
            raise ValueError("damping takes a 6x6 (or 6) linear and 6 quadratic coefficients")
        if np.any(np.linalg.eigvalsh(0.5 * (self.d_lin + self.d_lin.T)) < 0) or np.any(self.d_quad < 0):
            raise ValueError("damping must dissipate: linear part positive semi-definite, quadratic terms >= 0")

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        return _damping(self.d_lin, self.d_quad, state.nu_r)
