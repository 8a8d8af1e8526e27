"""The checks of one stream, a representation (kind, source) or a raw sensor (as the sensor declares itself:
``agents/diagnostic/sensors.py``): timeout (``timeout.py``), latency (``latency.py``), stuck value
(``stuck.py``) and spike gate with its innovation CUSUM (``spike.py``), fed each sample in that order.

The four share the stream: a silence, or a stuck value that moves again, starts the spike gate's line afresh.
Their evidence is applied to the stream's alarms as each sample is fed; the agent turns the alarms'
transitions into events, invalidations and restorations.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

from ..alarm import Alarm, Target
from ..params import StreamPolicy
from ..values import getter
from .latency import LatencyCheck
from .spike import SpikeCheck
from .stuck import StuckCheck
from .timeout import TimeoutCheck

__all__ = ["StreamMonitor"]


class StreamMonitor:
    """The per-stream checks: timeout, stuck, spike, latency, innovation CUSUM."""

    def __init__(self, name: str, policy: StreamPolicy, make_alarm: Callable[..., Alarm],
                 targets: Callable[[], tuple[Target, ...]]) -> None:
        self.name = name
        self.policy = p = policy
        self.read = getter(p.field) if p.field else None
        self.alarms = {
            "timeout": make_alarm("sensor.timeout", name, 0.0, p.restore_after, targets=targets),
            "stuck": make_alarm("sensor.stuck", name, 0.0, p.restore_after, targets=targets),
            "spike": make_alarm("sensor.spike", name, 0.0, p.restore_after, targets=targets),
            "delayed": make_alarm("sensor.delayed", name, p.latency_persist, p.restore_after, targets=targets),
        }
        self.timeout = TimeoutCheck(p, self.alarms["timeout"])
        self.latency = LatencyCheck(p, self.alarms["delayed"])
        self.stuck = StuckCheck(p, self.alarms["stuck"]) if p.field and p.stuck_samples else None
        self.spike = SpikeCheck(p, self.alarms["spike"])
        self.valueless_since: float | None = None  # arrival of the first sample without a value since one with

    # -- samples ------------------------------------------------------------

    def feed(self, t: float, arrival: float, value: float | None, gated: bool = True,
             floor: float | None = None) -> None:
        """One sample acquired at ``t`` and received at ``arrival``; ``value`` is the checked field.

        ``gated=False`` accepts the value without the spike gate (an angle at a singularity); ``floor`` raises
        the gate's sigma floor for this sample (a depth near the surface, where a broach moves it for real).
        """
        spike = self.spike
        if self.timeout.arrive(arrival):  # after a silence the old samples predict nothing
            spike.forget()
        self.latency.feed(t, arrival).apply()
        if value is None:
            if self.valueless_since is None:
                self.valueless_since = arrival
            return
        self.valueless_since = None
        spike.resume(t, self.timeout.timeout)
        if self.stuck is not None:
            evidence = self.stuck.feed(t, value)
            if self.stuck.released:  # the value moves again, from wherever it now is
                spike.forget()
            evidence.apply()
        evidence = spike.feed(t, value, gated, floor)
        if evidence is not None:
            evidence.apply()

    def last_accepted(self) -> float | None:
        """The last value the spike gate accepted, None after a fresh start."""
        return self.spike.last_accepted()

    @property
    def last_arrival(self) -> float | None:
        return self.timeout.last_arrival

    # the spike gate's state, as a stream's (the gate's line, its rejections and outcomes; what explains a move)

    @property
    def history(self) -> deque[tuple[float, float]]:
        return self.spike.history

    @property
    def rejections(self) -> deque[float]:
        return self.spike.rejections

    @property
    def outcomes(self) -> deque[bool]:
        return self.spike.outcomes

    @property
    def motion(self) -> Callable[[float], float | None] | None:
        return self.spike.motion

    @motion.setter
    def motion(self, value: Callable[[float], float | None] | None) -> None:
        self.spike.motion = value

    @property
    def motion_order(self) -> int:
        return self.spike.motion_order

    @motion_order.setter
    def motion_order(self, value: int) -> None:
        self.spike.motion_order = value

    @property
    def witness_lost(self) -> Callable[[], bool] | None:
        return self.spike.witness_lost

    @witness_lost.setter
    def witness_lost(self, value: Callable[[], bool] | None) -> None:
        self.spike.witness_lost = value

    def _motion_sigma(self, t: float) -> float | None:
        return self.spike.motion_sigma(t)

    # -- the slow tick ------------------------------------------------------

    def tick(self, now: float, suspended: bool) -> None:
        self.timeout.tick(now, suspended).apply()

    def trust(self) -> float:
        """1 - error density (PX4), lowered by half the innovation CUSUM's fraction of its threshold."""
        return self.spike.trust()
