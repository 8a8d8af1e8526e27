"""Housekeeping sensors: battery monitor, leak detector, internal (housing) pressure.

Battery: the state of charge drains at a constant average power P from a
capacity C (Wh), soc(t) = soc_0 - P t / (3600 C). The terminal voltage is
the pack's open-circuit voltage (a Li-ion NMC cell curve times the cells in
series) under the load current I = P / V through the internal resistance
R: V = E - I R, i.e. V = (E + sqrt(E^2 - 4 P R)) / 2.

Housing: a dry volume V_free of air sealed at p_0. After ``leak_start_s``
water comes in at ``ingress_rate_l_s``; the air is compressed isothermally
(Boyle), p = p_0 V_free / (V_free - V_w). The leak probe reads
``probe_wet_v`` once ``wet_volume_l`` has come in. A vehicle shares one
``HousingParams`` between its leak and internal-pressure sensors
(``power_sensors``); a mission overriding one must override both. An
injected leak-detector fault acts on the detector only, so a false alarm
is seen against an internal pressure that does not rise.

The leak detector's verdict is a boolean computed from the probe voltage,
so it applies the numeric faults (bias, drift, spike, noise_burst) to the
voltage itself, before the threshold: a ``bias`` of +3 V turns the alarm on.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt

from eaauvs import (ActiveFault, BatterySample, InternalPressureSample, LeakSample, Params, Sensor, SensorParams,
                    make_battery_sample, make_internal_pressure_sample, make_leak_sample)

__all__ = [
    "Battery", "BatteryParams", "LeakDetector", "LeakParams", "InternalPressure", "InternalPressureParams",
    "HousingParams", "flooded_volume_l", "housing_pressure", "open_circuit_voltage", "power_sensors",
]

P_ATM = 101325.0  # Pa
MAX_FLOODED_FRACTION = 0.95  # the air left is never compressed to nothing

# Open-circuit voltage of one Li-ion NMC cell (V) against state of charge: a typical curve.
_OCV_SOC = np.array((0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0))
_OCV_V = np.array((3.00, 3.30, 3.45, 3.55, 3.62, 3.68, 3.74, 3.80, 3.88, 3.96, 4.06, 4.20))


def open_circuit_voltage(soc: float, cells_series: int) -> float:
    return cells_series * float(np.interp(soc, _OCV_SOC, _OCV_V))


class HousingParams(Params):
    leak_start_s: float | None = Field(None, ge=0.0, description="s; when water starts coming in, none for dry")
    ingress_rate_l_s: NonNegativeFloat = Field(0.01, description="litres per second once leaking")
    free_volume_l: PositiveFloat = Field(5.0, description="air volume of the dry housing, litres")
    sealed_pressure_pa: PositiveFloat = Field(P_ATM, description="Pa inside when sealed")


def flooded_volume_l(t: float, h: HousingParams) -> float:
    if h.leak_start_s is None or t <= h.leak_start_s:
        return 0.0
    return min(h.ingress_rate_l_s * (t - h.leak_start_s), MAX_FLOODED_FRACTION * h.free_volume_l)


def housing_pressure(t: float, h: HousingParams) -> float:
    """Boyle: p = p_0 V_free / (V_free - V_w), Pa."""
    return h.sealed_pressure_pa * h.free_volume_l / (h.free_volume_l - flooded_volume_l(t, h))


# -- battery -----------------------------------------------------------------------------------

class BatteryParams(SensorParams):
    rate_hz: PositiveFloat = Field(1.0, description="Hz")
    capacity_wh: PositiveFloat = Field(266.0, description="Wh (a 4S 18 Ah pack)")
    average_power_w: NonNegativeFloat = Field(60.0, description="W drawn on average")
    initial_soc: float = Field(1.0, ge=0.0, le=1.0)
    cells_series: PositiveInt = 4
    internal_resistance_ohm: NonNegativeFloat = Field(0.03, description="ohm, whole pack")
    voltage_noise_v: NonNegativeFloat = Field(0.01, description="V (1 sigma)")
    current_noise_a: NonNegativeFloat = Field(0.05, description="A (1 sigma)")
    soc_noise: NonNegativeFloat = Field(0.002, description="fuel-gauge noise, fraction (1 sigma)")


class Battery(Sensor):
    name: ClassVar[str] = "battery"
    reads_internal: ClassVar[bool] = False
    block_normals: ClassVar[bool] = True
    Params: ClassVar[type[SensorParams]] = BatteryParams
    fields: ClassVar[tuple[str, ...]] = ("voltage",)
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py): the voltage, not the state of
    #: charge, which clips at 1.0 and repeats
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"battery": {
        "sample": BatterySample, "policy": {"field": "voltage"}, "produces": [], "role": "battery"}}

    def measure(self, state: Any, env: Any) -> BatterySample:
        p: BatteryParams = self.params  # type: ignore[assignment]
        soc = max(0.0, p.initial_soc - p.average_power_w * max(0.0, state.t) / (3600.0 * p.capacity_wh))
        e = open_circuit_voltage(soc, p.cells_series)
        power = p.average_power_w if soc > 0.0 else 0.0
        disc = e * e - 4.0 * power * p.internal_resistance_ohm
        v = 0.5 * (e + math.sqrt(disc)) if disc > 0.0 else 0.5 * e  # past max power: the pack collapses
        current = power / v
        normals = self.normals  # each draw rng.normal(0.0, scale), see NormalStream
        if p.voltage_noise_v:
            v += normals.normals(p.voltage_noise_v, 1)[0]
        if p.current_noise_a:
            current += normals.normals(p.current_noise_a, 1)[0]
        if p.soc_noise:
            soc = min(1.0, max(0.0, soc + normals.normals(p.soc_noise, 1)[0]))
        return make_battery_sample(state.t, v, current, soc)


# -- leak ----------------------------------------------------------------------------------------

class LeakParams(SensorParams):
    rate_hz: PositiveFloat = Field(1.0, description="Hz")
    housing: HousingParams = HousingParams()
    probe_wet_v: PositiveFloat = Field(3.3, description="probe output when wet, V")
    probe_noise_v: NonNegativeFloat = Field(0.01, description="V (1 sigma)")
    threshold_v: PositiveFloat = Field(1.65, description="alarm above this probe voltage, V")
    wet_volume_l: PositiveFloat = Field(0.005, description="water needed to wet the probe, litres")


class LeakDetector(Sensor):
    name: ClassVar[str] = "leak"
    reads_internal: ClassVar[bool] = False
    block_normals: ClassVar[bool] = True
    Params: ClassVar[type[SensorParams]] = LeakParams
    fields: ClassVar[tuple[str, ...]] = ()  # the numeric faults act on the probe before the threshold
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py)
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"leak": {
        "sample": LeakSample, "policy": {"field": "probe_voltage"}, "produces": [], "role": "leak"}}

    def __init__(self, params: LeakParams | None = None, name: str | None = None) -> None:
        super().__init__(params, name)
        self._active: dict[int, ActiveFault] = {}

    def on_fault(self, fault: ActiveFault, active: bool) -> None:
        if active:
            self._active[id(fault)] = fault
        else:
            self._active.pop(id(fault), None)

    def measure(self, state: Any, env: Any) -> LeakSample:
        p: LeakParams = self.params  # type: ignore[assignment]
        t = state.t
        wet = min(1.0, flooded_volume_l(t, p.housing) / p.wet_volume_l)
        v = p.probe_wet_v * wet
        noise2 = p.probe_noise_v ** 2
        for f in self._active.values():
            if f.type == "noise_burst":
                noise2 += f.magnitude ** 2
            else:  # a bias, drift or spike, as on any sensor's fields (the base marks a spike fired after this sample)
                amount = f.offset(t)
                if amount is not None:
                    v += amount
        if noise2:
            v += self.normals.normals(math.sqrt(noise2), 1)[0]  # rng.normal(0.0, sqrt(noise2)), see NormalStream
        return make_leak_sample(t, v > p.threshold_v, v)


# -- internal pressure ---------------------------------------------------------------------------

class InternalPressureParams(SensorParams):
    rate_hz: PositiveFloat = Field(1.0, description="Hz")
    housing: HousingParams = HousingParams()
    noise_pa: NonNegativeFloat = Field(5.0, description="Pa (1 sigma)")


class InternalPressure(Sensor):
    name: ClassVar[str] = "internal_pressure"
    reads_internal: ClassVar[bool] = False
    block_normals: ClassVar[bool] = True
    Params: ClassVar[type[SensorParams]] = InternalPressureParams
    fields: ClassVar[tuple[str, ...]] = ("pressure",)
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py): it corroborates a leak
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"internal_pressure": {
        "sample": InternalPressureSample, "policy": {"field": "pressure"}, "produces": [],
        "role": "housing_pressure"}}

    def measure(self, state: Any, env: Any) -> InternalPressureSample:
        p: InternalPressureParams = self.params  # type: ignore[assignment]
        value = housing_pressure(state.t, p.housing)
        if p.noise_pa:
            value += self.normals.normals(p.noise_pa, 1)[0]  # rng.normal(0.0, noise_pa), see NormalStream
        return make_internal_pressure_sample(state.t, value)


def power_sensors(housing: HousingParams | None = None, battery: BatteryParams | None = None) -> list[Sensor]:
    """Battery, leak and internal-pressure sensors sharing one housing."""
    h = housing if housing is not None else HousingParams()
    return [Battery(battery), LeakDetector(LeakParams(housing=h)), InternalPressure(InternalPressureParams(housing=h))]
