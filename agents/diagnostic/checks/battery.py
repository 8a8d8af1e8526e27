"""``danger.low_battery`` from ``sensor/battery``: the state of charge below ``low_battery_soc`` (a warning) or
``critical_battery_soc`` (an error) for ``battery_persist`` s."""

from __future__ import annotations

from typing import Any, Callable

from ..alarm import Alarm
from ..params import DiagnosticParams
from .base import Check, Evidence, Findings

__all__ = ["BatteryCheck"]


class BatteryCheck(Check):
    roles = frozenset({"battery"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm]) -> None:
        self.p = p
        self.low = make_alarm("danger.low_battery", "battery", p.battery_persist, 30.0)
        self.critical = make_alarm("danger.low_battery", "battery (critical)", p.battery_persist, 30.0,
                                   severity="error")

    def on_sample(self, role: str, name: str, arrival: float, sample: Any) -> Findings:
        p = self.p
        detail = {"soc": sample.soc, "voltage": sample.voltage}
        yield Evidence(self.low, sample.t, sample.soc < p.low_battery_soc, detail)
        yield Evidence(self.critical, sample.t, sample.soc < p.critical_battery_soc, detail)
