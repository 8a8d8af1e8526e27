"""``danger.leak`` from ``sensor/leak`` (latched, critical, as ArduSub latches its failsafes), with the housing
pressure's rise over its first samples as corroboration (``leak_corroboration_pa``)."""

from __future__ import annotations

import math
from typing import Any, Callable

from ..alarm import Alarm
from ..params import DiagnosticParams
from .base import Check, Evidence, Findings

__all__ = ["LeakCheck"]

BASELINE_SAMPLES = 5  # housing pressure samples averaged for its baseline


class LeakCheck(Check):
    roles = frozenset({"leak", "housing_pressure"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm]) -> None:
        self.p = p
        self.alarm = make_alarm("danger.leak", "leak detector", p.leak_persist, math.inf, severity="critical",
                                clear_event="")
        self.housing_baseline: list[float] = []
        self.housing_pressure: float | None = None

    def on_sample(self, role: str, name: str, arrival: float, sample: Any) -> Findings:
        if role == "leak":
            corroborated = self.housing_rise() >= self.p.leak_corroboration_pa
            yield Evidence(self.alarm, sample.t, sample.detected, {
                "probe_voltage": sample.probe_voltage, "corroborated": corroborated,
                "housing_rise_pa": self.housing_rise()})
        else:
            if len(self.housing_baseline) < BASELINE_SAMPLES:
                self.housing_baseline.append(sample.pressure)
            self.housing_pressure = sample.pressure

    def housing_rise(self) -> float:
        """Pa the housing pressure has risen over its baseline; 0 before any sample."""
        if not self.housing_baseline or self.housing_pressure is None:
            return 0.0
        return self.housing_pressure - sum(self.housing_baseline) / len(self.housing_baseline)
