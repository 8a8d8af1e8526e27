"""A single-beam echo sounder: an altimeter, a hull-range sonar, or a forward-looking obstacle sonar.

The beam leaves the sensor (vehicle position plus the lever arm) along
``direction_body`` rotated into NED, d = R d_b. It hits

- the hull, if the environment has one: for a plate with unit normal n
  (towards the water) and signed distance h > 0 of the sensor, the ray
  p + s d meets it at s = h / (-n . d) when -n . d > 0; a curved hull is
  handled by repeating that step from the hit point (Newton on distance);
- the bottom, if ``env.bottom_depth`` is set: s = (z_b - z) / d_z for a beam
  pointing down (equal to ``env.altitude`` for a level vehicle and a
  vertical beam);
- the obstacles (``env.obstacles``: spheres, vertical cylinders and walls;
  see ``eaauvs/environment.py``);

and reports the nearer hit. A beam of width ``beam_width_deg`` > 0 (full
angle at -3 dB) is approximated by its axis and ``beam_rays`` rays on the
cone of half that angle: an echo sounder reports the first echo anywhere
in its beam, so the shortest of these ranges is the reading (the beam is
conical and symmetric, so a ring of rays bounds it on every side). With
``beam_width_deg`` 0 only the axis is cast.

Noise is Gaussian with std proportional to the range. Out of
``[min_range_m, max_range_m]``, or on a random lost echo
(``dropout_probability``), the range is ``None``.

:func:`forward_sonar` is the obstacle-avoidance sonar, named ``sonar_forward``
(it publishes on ``sensor/sonar_forward``): a Tritech PA500 / Micron
echosounder class transducer looking ahead along body x, 0.3-50 m, a 6 deg
conical beam, 10 pings a second.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator

from eaauvs import Sensor, SensorParams, SonarSample, make_sonar_sample

__all__ = ["Sonar", "SonarParams", "ray_range", "beam_rays", "forward_sonar", "FORWARD_SONAR"]

PARALLEL_EPS = 1e-9  # |cos| below which a beam is taken as parallel to a surface
HULL_ITERATIONS = 4  # Newton steps for a curved hull (a plate needs one)
HULL_TOLERANCE_M = 1e-6
FORWARD_SONAR = "sonar_forward"  # the obstacle sonar's sensor name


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


def _bottom_range(env: Any, origin_z: float, down: np.ndarray) -> float | None:
    """The nearest hit of the bottom along rays from the depth ``origin_z`` (m) whose NED down components are
    ``down`` (one per ray): s = (z_b - z) / d_z over the rays pointing down; None without a bottom, from below
    it, or with no ray pointing down."""
    if env.bottom_depth is None:
        return None
    alt = env.bottom_depth - origin_z
    down = down[down > PARALLEL_EPS]
    return float((alt / down).min()) if alt > 0.0 and down.size else None


def _surface_range(origin: np.ndarray, direction_ned: np.ndarray, env: Any) -> float | None:
    """Distance (m) along one unit ray to the hull or an obstacle (the bottom aside)."""
    hits = []
    if env.hull is not None:
        s = _ray_hull(env.hull, origin, direction_ned)
        if s is not None:
            hits.append(s)
    if env.obstacles:
        s = env.ray_obstacles(origin, direction_ned)
        if s is not None:
            hits.append(s)
    return min(hits) if hits else None


def ray_range(origin: np.ndarray, direction_ned: np.ndarray, env: Any) -> float | None:
    """Distance (m) along the unit ray ``origin + s * direction_ned`` to the hull, the bottom or an obstacle."""
    d = np.asarray(direction_ned, dtype=float)
    hits = [s for s in (_surface_range(origin, d, env), _bottom_range(env, float(origin[2]), d[2:3])) if s is not None]
    return min(hits) if hits else None


def beam_rays(direction_body: tuple[float, float, float], width_deg: float, rays: int) -> np.ndarray:
    """Unit rays (body frame, one per row): the beam axis, then ``rays`` on the cone of half-angle width/2."""
    axis = np.asarray(direction_body, dtype=float)
    axis = axis / np.linalg.norm(axis)
    if width_deg <= 0.0:
        return axis[None, :]
    helper = np.array((0.0, 0.0, 1.0)) if abs(axis[2]) < 0.9 else np.array((1.0, 0.0, 0.0))
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    half = math.radians(0.5 * width_deg)
    ring = [math.cos(half) * axis + math.sin(half) * (math.cos(a) * e1 + math.sin(a) * e2)
            for a in np.linspace(0.0, 2.0 * math.pi, rays, endpoint=False)]
    return np.vstack([axis, *ring])


class SonarParams(SensorParams):
    rate_hz: PositiveFloat = Field(10.0, description="Hz")
    direction_body: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description="beam axis, body frame")
    position_body_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="lever arm, body frame, m")
    min_range_m: NonNegativeFloat = Field(0.3, description="m")
    max_range_m: PositiveFloat = Field(30.0, description="m")
    range_noise_fraction: NonNegativeFloat = Field(0.005, description="noise std per m of range")
    dropout_probability: float = Field(0.005, ge=0.0, le=1.0, description="chance a ping gets no echo")
    beam_width_deg: float = Field(0.0, ge=0.0, lt=90.0, description="full beam angle (-3 dB), deg; 0: the axis "
                                  "only")
    beam_rays: PositiveInt = Field(8, le=64, description="rays on the beam's edge cone (with a beam width)")

    @model_validator(mode="after")
    def _check(self) -> "SonarParams":
        if self.max_range_m <= self.min_range_m:
            raise ValueError("max_range_m must exceed min_range_m")
        if not any(self.direction_body):
            raise ValueError("direction_body must not be zero")
        return self


class Sonar(Sensor):
    name: ClassVar[str] = "sonar"
    reads_internal: ClassVar[bool] = False
    Params: ClassVar[type[SensorParams]] = SonarParams
    fields: ClassVar[tuple[str, ...]] = ("range",)
    #: what the diagnostic agent watches of it (agents/diagnostic/sensors.py), per sensor name: the altimeter
    #: (or a range to the hull: altitude-from-sonar with kind range) and the obstacle sonar are two streams of
    #: one model; ranges jump at edges: no spike gate
    diagnostics: ClassVar[dict[str, dict[str, Any]]] = {
        "sonar": {"sample": SonarSample, "policy": {"field": "range"}, "produces": ["altitude", "range"]},
        "sonar_forward": {"sample": SonarSample, "policy": {"field": "range"}, "produces": ["obstacle"]}}
    # block_normals stays False: a ping draws a uniform (the lost echo) before its normal, so the normals of
    # the generator cannot be drawn ahead

    def __init__(self, params: SensorParams | None = None, name: str | None = None) -> None:
        super().__init__(params, name)
        self._rays_for: SonarParams | None = None
        self._rays = np.zeros((0, 3))

    def rays(self) -> np.ndarray:
        p: SonarParams = self.params  # type: ignore[assignment]  # read each time: overrides replace it
        if self._rays_for is not p:
            self._rays, self._rays_for = beam_rays(p.direction_body, p.beam_width_deg, p.beam_rays), p
        return self._rays

    def measure(self, state: Any, env: Any) -> SonarSample:
        p: SonarParams = self.params  # type: ignore[assignment]
        r = state.R
        origin = state.position + r @ np.asarray(p.position_body_m, dtype=float)
        dirs = self.rays() @ r.T  # each ray in NED, one per row
        # the nearest echo of the beam: the bottom along every ray at once, then the hull and obstacles ray by ray
        # (ray_range, the distance along one ray, is made of the same two)
        rng_m = _bottom_range(env, float(origin[2]), dirs[:, 2])
        if env.hull is not None or env.obstacles:
            for d in dirs:
                s = _surface_range(origin, d, env)
                if s is not None and (rng_m is None or s < rng_m):
                    rng_m = s
        lost = p.dropout_probability > 0.0 and self.rng.random() < p.dropout_probability
        if rng_m is None or lost or not (p.min_range_m <= rng_m <= p.max_range_m):
            return make_sonar_sample(state.t, None)
        if p.range_noise_fraction:
            rng_m = max(0.0, rng_m + float(self.rng.normal(0.0, p.range_noise_fraction * rng_m)))
            if not (p.min_range_m <= rng_m <= p.max_range_m):
                # the range gate acts on the measured echo, as a sounder's does: an echo measured beyond its
                # range is no echo, never a range the sensor cannot give
                return make_sonar_sample(state.t, None)
        return make_sonar_sample(state.t, float(rng_m))


def forward_sonar(position_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0), enabled: bool = True) -> Sonar:
    """The forward-looking obstacle-avoidance echo sounder ``sonar_forward`` (PA500 / Micron echosounder class).

    0.3-50 m, a 6 deg conical beam (the PA500's at 500 kHz), 10 pings a second
    (a 50 m two-way path takes 67 ms), noise 0.5 % of range, 1 % of pings lost
    (a forward beam in the water column has weaker echoes than an altimeter).
    """
    return Sonar(SonarParams(direction_body=(1.0, 0.0, 0.0), position_body_m=position_body_m, min_range_m=0.3,
                             max_range_m=50.0, beam_width_deg=6.0, rate_hz=10.0, dropout_probability=0.01,
                             enabled=enabled), name=FORWARD_SONAR)
