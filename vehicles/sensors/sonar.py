"""A single-beam echo sounder (altimeter or hull-range sonar).

The beam leaves the sensor (vehicle position plus the lever arm) along
``direction_body`` rotated into NED, d = R d_b. It hits

- the hull, if the environment has one: for a plate with unit normal n
  (towards the water) and signed distance h > 0 of the sensor, the ray
  p + s d meets it at s = h / (-n . d) when -n . d > 0; a curved hull is
  handled by repeating that step from the hit point (Newton on distance);
- the bottom, if ``env.bottom_depth`` is set: s = (z_b - z) / d_z for a beam
  pointing down (equal to ``env.altitude`` for a level vehicle and a
  vertical beam);

and reports the nearer hit. Noise is Gaussian with std proportional to the
range. Out of ``[min_range_m, max_range_m]``, or on a random lost echo
(``dropout_probability``), the range is ``None``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from eaauvs.sensor_messages import SonarSample

from .base import Sensor, SensorParams

__all__ = ["Sonar", "SonarParams", "ray_range"]

PARALLEL_EPS = 1e-9  # |cos| below which a beam is taken as parallel to a surface
HULL_ITERATIONS = 4  # Newton steps for a curved hull (a plate needs one)
HULL_TOLERANCE_M = 1e-6


def _ray_hull(hull: Any, origin: np.ndarray, d: np.ndarray) -> float | None:
    h = hull.distance(origin)
    if h <= 0.0:
        return None  # on or behind the surface
    s = 0.0
    point = origin
    for _ in range(HULL_ITERATIONS):
        den = -float(np.asarray(hull.normal(point)) @ d)
        if den <= PARALLEL_EPS:
            return None
        s += h / den
        if s <= 0.0:
            return None
        point = origin + s * d
        h = hull.distance(point)
        if abs(h) < HULL_TOLERANCE_M:
            break
    return s


def ray_range(origin: np.ndarray, direction_ned: np.ndarray, env: Any) -> float | None:
    """Distance (m) along the unit ray ``origin + s * direction_ned`` to the hull or the bottom, or None."""
    hits = []
    if env.hull is not None:
        s = _ray_hull(env.hull, origin, direction_ned)
        if s is not None:
            hits.append(s)
    if env.bottom_depth is not None and direction_ned[2] > PARALLEL_EPS:
        alt = env.bottom_depth - float(origin[2])
        if alt > 0.0:
            hits.append(alt / float(direction_ned[2]))
    return min(hits) if hits else None


class SonarParams(SensorParams):
    rate_hz: PositiveFloat = Field(10.0, description="Hz")
    direction_body: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description="beam axis, body frame")
    position_body_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="lever arm, body frame, m")
    min_range_m: NonNegativeFloat = Field(0.3, description="m")
    max_range_m: PositiveFloat = Field(30.0, description="m")
    range_noise_fraction: NonNegativeFloat = Field(0.005, description="noise std per m of range")
    dropout_probability: float = Field(0.005, ge=0.0, le=1.0, description="chance a ping gets no echo")

    @model_validator(mode="after")
    def _check(self) -> "SonarParams":
        if self.max_range_m <= self.min_range_m:
            raise ValueError("max_range_m must exceed min_range_m")
        if not any(self.direction_body):
            raise ValueError("direction_body must not be zero")
        return self


class Sonar(Sensor):
    name: ClassVar[str] = "sonar"
    Params: ClassVar[type[SensorParams]] = SonarParams
    fields: ClassVar[tuple[str, ...]] = ("range",)

    def measure(self, state: Any, env: Any) -> SonarSample:
        p: SonarParams = self.params  # type: ignore[assignment]  # read each time: overrides replace it
        d_body = np.asarray(p.direction_body, dtype=float)
        origin = state.position + state.R @ np.asarray(p.position_body_m, dtype=float)
        rng_m = ray_range(origin, state.R @ (d_body / np.linalg.norm(d_body)), env)
        lost = p.dropout_probability > 0.0 and self.rng.random() < p.dropout_probability
        if rng_m is None or lost or not (p.min_range_m <= rng_m <= p.max_range_m):
            return SonarSample(t=state.t, range=None)
        if p.range_noise_fraction:
            rng_m = max(0.0, rng_m + float(self.rng.normal(0.0, p.range_noise_fraction * rng_m)))
        return SonarSample(t=state.t, range=float(rng_m))
