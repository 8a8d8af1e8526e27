"""A stream's latency: a sample that arrives more than ``max_latency`` s after its acquisition is late; late for
``latency_persist`` s, the stream is ``sensor.delayed``."""

from __future__ import annotations

from ..alarm import Alarm
from ..params import StreamPolicy
from .base import Evidence

__all__ = ["LatencyCheck"]


class LatencyCheck:
    """Acquisition against arrival, per sample."""

    def __init__(self, policy: StreamPolicy, alarm: Alarm) -> None:
        self.max_latency = policy.max_latency
        self.alarm = alarm

    def feed(self, t: float, arrival: float) -> Evidence:
        return Evidence(self.alarm, arrival, arrival - t > self.max_latency)
