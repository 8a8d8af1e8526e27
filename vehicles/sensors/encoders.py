"""Incremental wheel encoders (a tracked or wheeled hull crawler).

Reads the plant's ``state.internal``:

- ``wheel_left_angle_rad``, ``wheel_right_angle_rad``: accumulated wheel angles;
- ``wheel_left_speed_rad_s``, ``wheel_right_speed_rad_s``: wheel speeds.

Ticks are the angle quantised to ``counts_per_rev`` per turn,
floor(angle * N / 2 pi) (exact: a counter does not add noise); speeds carry
white noise (the speed estimate of the drive electronics). A vehicle that
does not publish the angles gets no sample (``None``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt

from eaauvs import EncoderSample, Sensor, SensorParams, make_encoder_sample

__all__ = ["WheelEncoders", "EncoderParams", "INTERNAL_KEYS"]

INTERNAL_KEYS = ("wheel_left_angle_rad", "wheel_right_angle_rad", "wheel_left_speed_rad_s", "wheel_right_speed_rad_s")


class EncoderParams(SensorParams):
    rate_hz: PositiveFloat = Field(50.0, description="Hz")
    counts_per_rev: PositiveInt = Field(4096, description="ticks per wheel revolution")
    speed_noise_rad_s: NonNegativeFloat = Field(0.01, description="wheel-speed white noise, rad/s (1 sigma)")


class WheelEncoders(Sensor):
    name: ClassVar[str] = "encoders"
    Params: ClassVar[type[SensorParams]] = EncoderParams
    block_normals: ClassVar[bool] = True
    fields: ClassVar[tuple[str, ...]] = ("left_speed", "right_speed")
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py)
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {"encoders": {
        "sample": EncoderSample, "policy": {"field": "left_speed"}, "produces": ["odometry"]}}

    def measure(self, state: Any, env: Any) -> EncoderSample | None:
        p: EncoderParams = self.params  # type: ignore[assignment]
        internal = state.internal
        if any(k not in internal for k in INTERNAL_KEYS):
            return None
        n = p.counts_per_rev
        ticks = [math.floor(float(internal[k]) * n / (2.0 * math.pi)) for k in INTERNAL_KEYS[:2]]
        speeds = [float(internal[k]) for k in INTERNAL_KEYS[2:]]
        if p.speed_noise_rad_s:  # two draws of rng.normal(0.0, speed_noise_rad_s), see NormalStream
            speeds = [s + z for s, z in zip(speeds, self.normals.normals(p.speed_noise_rad_s, 2))]
        return make_encoder_sample(state.t, ticks[0], ticks[1], speeds[0], speeds[1], n)
