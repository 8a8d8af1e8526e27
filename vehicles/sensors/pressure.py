"""A depth (absolute pressure) sensor.

    p = p_atm + P_h(d),    P_h(d) = integral_0^d rho(z) g dz,

with d the depth of the sensor (the vehicle's depth plus its lever arm
rotated into NED) and rho(z) = ``env.density(z)``, the EOS-80 density with
the compression of the water column above; the integral is Simpson's rule
over ``SIMPSON_INTERVALS`` intervals (rho is smooth, nearly linear in z).
Above the surface P_h = 0. Noise is white and Gaussian, then the output is
quantised to ``resolution_pa`` (a 24-bit converter's step).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import PressureSample, Sensor, SensorParams, make_pressure_sample

__all__ = ["PressureSensor", "PressureParams", "hydrostatic_pressure", "depth_from_pressure", "P_ATM"]

P_ATM = 101325.0  # Pa, standard atmosphere
SIMPSON_INTERVALS = 8  # even
_SIMPSON_INNER = tuple((k, 4.0 if k % 2 else 2.0) for k in range(1, SIMPSON_INTERVALS))  # (k, Simpson weight)


def hydrostatic_pressure(depth: float, env: Any) -> float:
    """P_h(d) = integral_0^d rho(z) g dz (Pa), Simpson's rule; 0 above the surface."""
    if depth <= 0.0:
        return 0.0
    h = depth / SIMPSON_INTERVALS
    density = env.density
    total = density(0.0) + density(depth)
    for k, w in _SIMPSON_INNER:
        total += w * density(k * h)
    return env.g * total * h / 3.0


def depth_from_pressure(pressure: float, env: Any, atmospheric_pa: float = P_ATM) -> float:
    """The depth (m) whose absolute pressure is ``pressure``: Newton on ``hydrostatic_pressure``."""
    gauge = pressure - atmospheric_pa
    d = max(0.0, gauge / (env.rho * env.g))
    for _ in range(6):
        step = (hydrostatic_pressure(d, env) - gauge) / (env.density(d) * env.g)
        d -= step
        if abs(step) < 1e-9:
            break
    return d


class PressureParams(SensorParams):
    rate_hz: PositiveFloat = Field(10.0, description="Hz")
    noise_pa: NonNegativeFloat = Field(10.0, description="white noise, Pa (1 sigma), about 1 mm of water")
    resolution_pa: NonNegativeFloat = Field(2.0, description="quantisation step, Pa; 0 for none")
    atmospheric_pa: PositiveFloat = Field(P_ATM, description="Pa at the surface")
    position_body_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="lever arm, body frame, m")


class PressureSensor(Sensor):
    name: ClassVar[str] = "pressure"
    reads_internal: ClassVar[bool] = False
    Params: ClassVar[type[SensorParams]] = PressureParams
    block_normals: ClassVar[bool] = True
    fields: ClassVar[tuple[str, ...]] = ("pressure",)
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py): sample, check policy, products
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"pressure": {
        "sample": PressureSample, "policy": {"field": "pressure", "spike_sigma_floor": 100.0},  # Pa: 1 cm of water
        "produces": ["depth"], "role": "pressure"}}

    def measure(self, state: Any, env: Any) -> PressureSample:
        p: PressureParams = self.params  # type: ignore[assignment]
        depth = state.depth
        if any(p.position_body_m):
            depth += float(state.R[2] @ np.asarray(p.position_body_m))
        value = p.atmospheric_pa + hydrostatic_pressure(depth, env)
        if p.noise_pa:
            value += 0.0 + p.noise_pa * self.normals.standard(1)[0]  # rng.normal(0.0, noise_pa), see NormalStream
        if p.resolution_pa:
            value = p.resolution_pa * math.floor(value / p.resolution_pa + 0.5)
        return make_pressure_sample(state.t, value)
