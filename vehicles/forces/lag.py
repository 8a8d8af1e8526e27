"""A first-order actuator lag, advanced exactly over each integration step (a servo, a shaft).

    a <- a + (a_cmd - a) (1 - exp(-dt / T)),     a <- a_cmd when T = 0.

:func:`lag_step` is the law, one function: a vehicle's compiled tick (the torpedo's) calls it compiled, the
contributors' ``advance`` run the same function in Python (:data:`lag_step_py`: a scalar, cheaper than a
call into compiled code, and the same operations). :class:`LaggedActuator` gives a contributor the factor
1 - exp(-dt / T), computed once per step size.
"""

from __future__ import annotations

import math

from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

__all__ = ["lag_step", "lag_step_py", "LaggedActuator", "NO_LAG"]

NO_LAG = -1.0  # the factor of an actuator without a lag (T = 0): it takes the command


@njit(cache=True)
def lag_step(value: float, command: float, factor: float) -> float:
    """The lagged value after one step: ``command`` when ``factor`` is :data:`NO_LAG`."""
    if factor < 0.0:
        return command
    return value + (command - value) * factor


lag_step_py = lag_step.py_func  # the same law, interpreted


class LaggedActuator:
    """A contributor with a first-order lag of ``time_constant`` (s)."""

    time_constant: float
    _lag_a: float = math.nan  # -dt / T of the cached factor
    _lag: float = 0.0

    def lag_factor(self, dt: float) -> float:
        """1 - exp(-dt / T) for a step of ``dt`` (cached for the last step size); :data:`NO_LAG` for T = 0."""
        if self.time_constant == 0.0:
            return NO_LAG
        a = -dt / self.time_constant
        if a != self._lag_a:
            self._lag_a, self._lag = a, -math.expm1(a)
        return self._lag
