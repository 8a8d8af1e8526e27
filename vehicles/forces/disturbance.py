"""The Searazor paper's disturbance: a force F_dis(t) (sinusoid + Gaussian noise) at a lever arm.

The force acts along ``direction`` (body frame, unit) at ``lever_arm`` (m,
body frame) from the origin, so it also puts the moment lever_arm x F on the
hub (seed 000, Figure 11).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState

__all__ = ["Disturbance", "disturbance_add", "disturbance_force"]


@njit(cache=True)
def disturbance_add(f: float, direction: np.ndarray, moment_per_newton: np.ndarray, tau: np.ndarray) -> None:
    """tau += F_dis along ``direction`` and its moment, ``moment_per_newton`` = lever_arm x direction (body)."""
    for i in range(3):
        tau[i] += f * direction[i]
        tau[3 + i] += f * moment_per_newton[i]


@njit(cache=True)
def disturbance_force(f: float, direction: np.ndarray, moment_per_newton: np.ndarray) -> np.ndarray:
    """:meth:`Disturbance.force`: :func:`disturbance_add` on zeros."""
    tau = np.zeros(6)
    disturbance_add(f, direction, moment_per_newton, tau)
    return tau


class Disturbance(Contributor):
    name = "disturbance"

    def __init__(self, direction: Sequence[float] = (1.0, 0.0, 0.0), lever_arm: Sequence[float] = (0.0, 0.0, 0.0)):
        d = np.asarray(direction, dtype=float)
        self.direction = d / np.linalg.norm(d)
        self.lever_arm = np.asarray(lever_arm, dtype=float)
        self._moment_per_newton = np.cross(self.lever_arm, self.direction)
        self._moment_arm = float(np.linalg.norm(self._moment_per_newton))  # m
        self.last = 0.0

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        f = env.disturbance(state.t)
        self.last = f
        return disturbance_force(f, self.direction, self._moment_per_newton)

    def internal(self) -> dict[str, float]:
        return {"disturbance_force_n": self.last,
                "disturbance_moment_nm": self.last * self._moment_arm}
