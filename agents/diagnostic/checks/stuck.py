"""A stuck value (PX4): unchanged (within ``stuck_epsilon``) for ``stuck_samples`` samples and
``stuck_duration`` s."""

from __future__ import annotations

from eaauvs import StuckDetector

from ..alarm import Alarm
from ..params import StreamPolicy
from .base import Evidence

__all__ = ["StuckCheck"]


class StuckCheck:
    """The checked field of one stream, sample by sample."""

    def __init__(self, policy: StreamPolicy, alarm: Alarm) -> None:
        self.detector = StuckDetector(epsilon=policy.stuck_epsilon, samples=policy.stuck_samples,
                                      duration=policy.stuck_duration)
        self.alarm = alarm
        self.released = False  # the last sample moved a value held stuck: it moves again, from wherever it is

    def feed(self, t: float, value: float) -> Evidence:
        stuck = self.detector.sample(t, value)
        self.released = not stuck and self.alarm.active
        return Evidence(self.alarm, t, stuck)
