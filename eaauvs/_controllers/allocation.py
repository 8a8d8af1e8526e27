"""Thrust allocation: thruster forces f for a demanded generalised force tau = B f.

The unconstrained solution is the pseudo-inverse f = B^+ tau (the minimum-norm
one, Fossen 2021, eq. 11.202). When it violates a thruster's limits, the
bounded least-squares problem min |B f - tau| with f_min <= f <= f_max is
solved instead (scipy's ``lsq_linear``), so a saturated demand is met as well
as the thrusters can, and the result says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["ThrustAllocator", "Allocation"]


@dataclass(frozen=True)
class Allocation:
    forces: np.ndarray  # N, one per thruster
    achieved: np.ndarray  # B f
    saturated: bool


class ThrustAllocator:
    """``configuration``: B, one row per controlled DOF, one column per thruster."""

    def __init__(self, configuration: np.ndarray, f_min: Sequence[float], f_max: Sequence[float]) -> None:
        # scipy (0.5 s to import) when an allocator is built, as a plant sets up, not when a vehicle's module
        # is imported to check a mission; never on the first saturated step, which would hold the loop
        from scipy.optimize import lsq_linear

        self._lsq_linear = lsq_linear
        self.B = np.asarray(configuration, dtype=float)
        self.f_min = np.asarray(f_min, dtype=float)
        self.f_max = np.asarray(f_max, dtype=float)
        if self.B.shape[1] != self.f_min.size or self.f_min.shape != self.f_max.shape:
            raise ValueError("one limit per thruster (column of B)")
        if np.linalg.matrix_rank(self.B) < self.B.shape[0]:
            raise ValueError("the thrusters cannot produce every demanded degree of freedom (B is rank deficient)")
        self.B_pinv = np.linalg.pinv(self.B)

    def allocate(self, tau: Sequence[float]) -> Allocation:
        tau = np.asarray(tau, dtype=float)
        f = self.B_pinv @ tau
        if np.all(f >= self.f_min - 1e-12) and np.all(f <= self.f_max + 1e-12):
            return Allocation(f, self.B @ f, False)
        f = self._lsq_linear(self.B, tau, bounds=(self.f_min, self.f_max), method="bvls").x
        return Allocation(f, self.B @ f, True)
