"""A PID controller as action agents need it.

- derivative on the measurement (no kick when the setpoint steps), low-pass
  filtered with time constant ``derivative_tau`` (first order, discretised
  exactly for the step);
- output saturation to [out_min, out_max];
- anti-windup by conditional integration: the integrator does not move in the
  direction that would push a saturated output further;
- an optional output rate limit (units per second);
- angle-wrapping for headings (``wrap=True`` takes the error modulo 2 pi).

``update(setpoint, measurement, dt)`` returns the command. ``dt`` comes from the
caller's clock; a non-positive or non-finite dt, setpoint or measurement is
refused (returns the last output, counts it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["PID", "PIDGains", "RateLimiter", "RateLoop"]


class PIDGains(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    kp: float = Field(1.0, ge=0.0)
    ki: float = Field(0.0, ge=0.0)
    kd: float = Field(0.0, ge=0.0)
    derivative_tau: float = Field(0.05, ge=0.0, description="s, derivative filter time constant")
    out_min: float = -math.inf
    out_max: float = math.inf
    rate_limit: float | None = Field(None, gt=0.0, description="output units per second")
    wrap: bool = Field(False, description="treat the error as an angle (rad)")

    @model_validator(mode="after")
    def _limits(self) -> "PIDGains":
        if not self.out_min < self.out_max:
            raise ValueError("out_min must be below out_max")
        return self


class RateLimiter:
    """Limits how fast a signal may change (units per second)."""

    def __init__(self, rate: float, initial: float = 0.0) -> None:
        self.rate = rate
        self.value = initial

    def update(self, target: float, dt: float) -> float:
        step = self.rate * dt
        self.value += max(-step, min(step, target - self.value))
        return self.value


@dataclass
class PID:
    gains: PIDGains
    integral: float = 0.0
    derivative: float = 0.0
    output: float = 0.0
    refused: int = 0
    _last_measurement: float | None = None

    def reset(self) -> None:
        self.integral = self.derivative = self.output = 0.0
        self._last_measurement = None

    def update(self, setpoint: float, measurement: float, dt: float) -> float:
        g = self.gains
        if not (math.isfinite(setpoint) and math.isfinite(measurement) and math.isfinite(dt) and dt > 0.0):
            self.refused += 1
            return self.output
        error = setpoint - measurement
        if g.wrap:
            error = math.remainder(error, math.tau)
        if self._last_measurement is not None:
            dm = measurement - self._last_measurement
            if g.wrap:
                dm = math.remainder(dm, math.tau)
            raw = -dm / dt
            a = math.exp(-dt / g.derivative_tau) if g.derivative_tau > 0 else 0.0
            self.derivative = a * self.derivative + (1.0 - a) * raw
        self._last_measurement = measurement
        unsat = g.kp * error + g.ki * self.integral + g.kd * self.derivative
        saturated_high = unsat >= g.out_max and error > 0
        saturated_low = unsat <= g.out_min and error < 0
        if not (saturated_high or saturated_low):
            self.integral += error * dt
        out = g.kp * error + g.ki * self.integral + g.kd * self.derivative
        out = max(g.out_min, min(g.out_max, out))
        if g.rate_limit is not None:
            step = g.rate_limit * dt
            out = self.output + max(-step, min(step, out - self.output))
        self.output = out
        return out


@dataclass
class RateLoop:
    """A PID whose derivative is a measured rate: u = ff + kp e + ki int e - kd rate, saturated.

    ``e = setpoint - measurement`` (modulo 2 pi when ``wrap``). Anti-windup by
    conditional integration: the integral does not move while the output is
    saturated in the direction the error would push it; ``integral_limit``
    bounds ki int e (output units), and the integral moves only while |e|
    is within ``integral_zone`` (a large step is the proportional and rate
    terms' job; integrating through it is what makes a PI overshoot).
    ``update`` returns the command; a
    non-finite input returns the last command.
    """

    kp: float
    ki: float
    kd: float
    out_min: float
    out_max: float
    wrap: bool = False
    integral_limit: float = math.inf
    integral_zone: float = math.inf
    integral: float = 0.0
    output: float = 0.0

    def reset(self) -> None:
        self.integral = 0.0
        self.output = 0.0

    def update(self, setpoint: float, measurement: float, rate: float, dt: float, ff: float = 0.0) -> float:
        # x - x is 0.0 exactly when x is finite (NaN otherwise): all five finite, in one expression
        if not ((setpoint - setpoint) + (measurement - measurement) + (rate - rate) + (dt - dt) + (ff - ff) == 0.0) \
                or dt <= 0.0:
            return self.output
        e = setpoint - measurement
        if self.wrap:
            e = math.remainder(e, math.tau)
        ki = self.ki
        base = ff + self.kp * e - self.kd * rate
        integral = self.integral + e * dt if abs(e) <= self.integral_zone else self.integral
        if ki > 0.0:  # max(-b, min(b, integral)) with b = integral_limit / ki, the calls spelt out
            bound = self.integral_limit / ki
            m = integral if integral < bound else bound
            integral = m if m > -bound else -bound
        u = base + ki * integral
        hi, lo = self.out_max, self.out_min
        if not ((u > hi and e > 0.0) or (u < lo and e < 0.0)):
            self.integral = integral
        u = base + ki * self.integral
        m = u if u < hi else hi  # max(lo, min(hi, u)), spelt out
        self.output = out = m if m > lo else lo
        return out
