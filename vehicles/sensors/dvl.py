"""A Doppler velocity log locked on the bottom.

It measures the body-frame velocity over the ground, nu[0:3] (not the
velocity through the water, nu_r), with per-axis Gaussian noise of std
sqrt(sigma_0^2 + (k |v|)^2): a floor plus a scale-factor part. It has bottom
lock only while the altitude (``env.altitude``, the vertical distance to the
bottom) is inside ``[min_altitude_m, max_altitude_m]``; without lock the
sample says so and carries no velocity. Tilt is neglected for the lock.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Mapping

from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from eaauvs import DvlSample, Sensor, SensorParams, make_dvl_sample

__all__ = ["Dvl", "DvlParams"]


class DvlParams(SensorParams):
    rate_hz: PositiveFloat = Field(5.0, description="Hz")
    velocity_noise_m_s: NonNegativeFloat = Field(0.005, description="per-axis noise floor, m/s (1 sigma)")
    velocity_noise_fraction: NonNegativeFloat = Field(0.002, description="per-axis noise per unit speed")
    altitude_noise_fraction: NonNegativeFloat = Field(0.005, description="altitude noise per m of altitude")
    min_altitude_m: NonNegativeFloat = Field(0.5, description="m")
    max_altitude_m: PositiveFloat = Field(80.0, description="m")

    @model_validator(mode="after")
    def _ordered(self) -> "DvlParams":
        if self.max_altitude_m <= self.min_altitude_m:
            raise ValueError("max_altitude_m must exceed min_altitude_m")
        return self


class Dvl(Sensor):
    name: ClassVar[str] = "dvl"
    reads_internal: ClassVar[bool] = False
    Params: ClassVar[type[SensorParams]] = DvlParams
    block_normals: ClassVar[bool] = True
    fields: ClassVar[tuple[str, ...]] = ("velocity",)
    field_sizes: ClassVar[Mapping[str, int]] = {"velocity": 3}
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py)
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"dvl": {
        "sample": DvlSample, "policy": {"field": "velocity.0", "spike_sigma_floor": 0.02},
        "produces": ["velocity"], "role": "dvl"}}

    def measure(self, state: Any, env: Any) -> DvlSample:
        p: DvlParams = self.params  # type: ignore[assignment]
        altitude = env.altitude(state.depth)
        if altitude is None or not (p.min_altitude_m <= altitude <= p.max_altitude_m):
            return make_dvl_sample(state.t, False)
        v = state.x[7:10]
        v0, v1, v2 = v.tolist()
        # |v| as np.linalg.norm computes it for a float vector, sqrt(v . v), without its checks
        std = math.hypot(p.velocity_noise_m_s, p.velocity_noise_fraction * math.sqrt(v.dot(v)))
        alt_frac = p.altitude_noise_fraction
        # the draws of rng.normal(0.0, std, 3) and rng.normal(0.0, alt_frac * altitude), in that order, each
        # 0.0 + scale * z (see NormalStream)
        z = self.normals.standard((3 if std else 0) + (1 if alt_frac else 0))
        if std:
            v0, v1, v2 = v0 + (0.0 + std * z[0]), v1 + (0.0 + std * z[1]), v2 + (0.0 + std * z[2])
        if alt_frac:
            altitude = max(0.0, altitude + (0.0 + alt_frac * altitude * z[-1]))
        return make_dvl_sample(state.t, True, (v0, v1, v2), float(altitude))
