"""A stream's timeout: silent for ``timeout_periods`` times its period, configured (``rate_hz``) or learned (the
median of its last inter-arrival intervals), floored at ``min_timeout``. Arrival times, not acquisition times:
a late stream is the latency check's."""

from __future__ import annotations

import math
from collections import deque

from eaauvs import TimeoutDetector

from ..alarm import Alarm
from ..params import StreamPolicy
from .base import Evidence

__all__ = ["TimeoutCheck", "INTERVALS_KEPT", "MIN_INTERVALS"]

INTERVALS_KEPT = 16  # inter-arrival intervals behind the learned period (median)
MIN_INTERVALS = 3  # before this many, a stream without a configured rate has no timeout


class TimeoutCheck:
    """The arrivals of one stream, its period and its timeout (``sensor.timeout``)."""

    def __init__(self, policy: StreamPolicy, alarm: Alarm) -> None:
        self.policy = policy
        self.alarm = alarm
        self.period: float | None = 1.0 / policy.rate_hz if policy.rate_hz else None
        self.detector = TimeoutDetector(timeout=math.inf)
        self._intervals: deque[float] = deque(maxlen=INTERVALS_KEPT)
        self._last_arrival: float | None = None
        self.last_arrival: float | None = None
        self.samples = 0

    @property
    def timeout(self) -> float:
        """s of silence that is a timeout (inf until the period is known)."""
        return self.detector.timeout

    def arrive(self, arrival: float) -> bool:
        """One sample received at ``arrival``; True when it ends a silence longer than the timeout (after which
        the stream's old samples predict nothing)."""
        silence = False
        last = self._last_arrival
        if last is not None and arrival > last:
            gap = arrival - last
            if gap <= self.detector.timeout:  # a dropout must not teach a slow rate
                self._intervals.append(gap)
            else:
                silence = True
        self._last_arrival = self.last_arrival = arrival
        self.detector.sample(arrival)
        self.samples += 1
        if self.period is None and len(self._intervals) >= MIN_INTERVALS:
            self.learn()
        return silence

    def learn(self) -> None:
        p = self.policy
        if p.rate_hz is None and len(self._intervals) >= MIN_INTERVALS:
            self.period = sorted(self._intervals)[len(self._intervals) // 2]
        if self.period is not None:
            self.detector.timeout = max(p.min_timeout, p.timeout_periods * self.period)

    def tick(self, now: float, suspended: bool) -> Evidence:
        """``suspended``: the producer is inhibited or reports itself inactive, or its sensor sends samples
        without a value; its silence is then no timeout."""
        self.learn()
        timed_out = not suspended and self.period is not None and self.detector.timed_out(now)
        if suspended:
            self._last_arrival = None  # a reactivated stream starts a fresh interval
        return Evidence(self.alarm, now, timed_out)
