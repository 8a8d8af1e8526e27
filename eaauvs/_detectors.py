"""Detectors for one stream of values, each small and testable on its own.

They follow what trusted systems do (see ``shared/reference/diagnostics.md``):

- :class:`TimeoutDetector`: no sample for longer than a timeout (PX4
  ``DataValidator``; DUNE reports an entity silent for 5 s as failed);
- :class:`StuckDetector`: the value has not changed by more than ``epsilon``
  for ``samples`` samples *and* ``duration`` seconds (PX4 uses 100 samples);
  real sensors always move by their noise, so a frozen value is a fault;
- :class:`SpikeGate`: the normalised innovation against a prediction exceeds
  a gate (PX4 EKF2 gates at 5 sigma); the test ratio innovation/gate is
  reported;
- :class:`Cusum`: a two-sided cumulative sum on a residual catches a slow
  drift that every single-step gate passes;
- :class:`Persistence`: a condition must hold for ``on`` seconds to raise and
  be absent for ``off`` seconds to clear (hysteresis), so one glitch raises
  no alarm and a flapping sensor does not flap the vehicle (DUNE damps more
  than 3 transitions in 4 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["TimeoutDetector", "StuckDetector", "SpikeGate", "Cusum", "Persistence"]


@dataclass
class TimeoutDetector:
    timeout: float
    last_t: float | None = None

    def sample(self, t: float) -> None:
        self.last_t = t

    def silent_for(self, now: float) -> float:
        return math.inf if self.last_t is None else now - self.last_t

    def timed_out(self, now: float) -> bool:
        return self.silent_for(now) > self.timeout


@dataclass
class StuckDetector:
    epsilon: float = 1e-6
    samples: int = 20
    duration: float = 1.0
    _ref: float | None = None
    _since: float = 0.0
    _count: int = 0

    def sample(self, t: float, value: float) -> bool:
        """Feed one value; True while the value is stuck."""
        if self._ref is None or abs(value - self._ref) > self.epsilon:
            self._ref, self._since, self._count = value, t, 1
            return False
        self._count += 1
        return self._count >= self.samples and t - self._since >= self.duration

    @property
    def stuck_since(self) -> float:
        return self._since


@dataclass
class SpikeGate:
    """Gate on |innovation| / sigma; sigma is the larger of a floor and a running estimate."""

    gate: float = 5.0
    sigma_floor: float = 1e-3
    alpha: float = 0.02  # weight of the newest squared innovation in the variance estimate
    variance: float | None = None
    ratio: float = 0.0

    def test(self, innovation: float) -> bool:
        """True when the innovation passes the gate.

        The variance learns from every sample, each clipped at the gate
        (winsorised), so the gate adapts to the stream's real noise while one
        spike moves it by a bounded factor.
        """
        var = self.variance if self.variance is not None else self.sigma_floor**2
        sigma = max(self.sigma_floor, math.sqrt(var))
        self.ratio = abs(innovation) / (self.gate * sigma)
        sq = min(innovation * innovation, (self.gate * sigma) ** 2)
        self.variance = sq if self.variance is None else (1 - self.alpha) * self.variance + self.alpha * sq
        return self.ratio <= 1.0


@dataclass
class Cusum:
    """Page's two-sided CUSUM on a residual r with allowance k and threshold h (same units as r * samples)."""

    k: float
    h: float
    high: float = 0.0
    low: float = 0.0

    def sample(self, residual: float) -> bool:
        self.high = max(0.0, self.high + residual - self.k)
        self.low = max(0.0, self.low - residual - self.k)
        return self.high > self.h or self.low > self.h

    def reset(self) -> None:
        self.high = self.low = 0.0


@dataclass
class Persistence:
    """Raise after ``on`` s of a condition, clear after ``off`` s without it; counts transitions."""

    on: float
    off: float
    active: bool = False
    transitions: list[float] = field(default_factory=list)
    _since: float | None = None

    def update(self, t: float, condition: bool) -> bool:
        """Feed the condition at time t; returns the (debounced) state."""
        if condition != self.active:
            if self._since is None:
                self._since = t
            if t - self._since >= (self.on if condition else self.off):
                self.active = condition
                self._since = None
                self.transitions.append(t)
        else:
            self._since = None
        return self.active

    def flapping(self, now: float, window: float = 4.0, count: int = 3) -> bool:
        return sum(1 for t in self.transitions if now - t <= window) > count
