"""The environment a plant lives in: water, gravity, current, disturbance, hull, bottom, obstacles.

Sea-water density is :func:`eaauvs.physics.seawater_density` (EOS-80), as the
perception agents that invert hydrostatics use it.

Obstacles are fixed solids that the acoustic sensors see (the camera draws
only the hull and the floor): a :class:`Sphere`, a :class:`VerticalCylinder`
and a :class:`VerticalWall` (a finite vertical plane), each with the exact
intersection of a ray ``o + s d`` (``|d| = 1``, s >= 0) with its surface:

- sphere (centre c, radius a): s^2 + 2 b s + k = 0 with b = d.(o - c),
  k = |o - c|^2 - a^2; s = -b - sqrt(b^2 - k) from outside (k > 0);
- vertical cylinder (axis through (c_n, c_e), radius a, depths top to
  bottom): the same in the horizontal plane, with the horizontal parts of
  o - c and d (a vertical ray never meets the side), kept if the hit's depth
  is within [top, bottom] (the end caps are not modelled: a ray reaching
  the cylinder from above or below its ends misses it);
- vertical wall (the segment from ``start`` to ``end``, depths top to
  bottom): with horizontal unit normal n and signed distance h = n.(o - p0),
  s = -h / (n.d) when that is positive, kept if the hit lies on the segment
  and between the depths. A wall is two-sided.

A ray that starts inside a solid sees nothing of it (the sensor is flooded
or buried; an echo sounder reports nothing it can use).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .physics import G, seawater_density

__all__ = ["seawater_density", "Environment", "HullSurface", "PlateHull", "G", "Obstacle", "Sphere",
           "VerticalCylinder", "VerticalWall", "obstacle_from_spec"]

PARALLEL_EPS = 1e-9  # |cos| below which a ray is taken as parallel to a surface


class HullSurface(Protocol):
    """A surface the vehicle can stand on. ``distance`` is signed, positive on the water side."""

    def distance(self, point_ned: np.ndarray) -> float: ...

    def normal(self, point_ned: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class PlateHull:
    """A flat plate through ``origin`` (NED, m), inclined by ``inclination`` (rad) from horizontal.

    Inclination 0 is a floor below the vehicle (normal up, -z); pi/2 is a wall
    facing south (normal -x), which a climber ascends towards -z. A curved hull
    implements the same two methods.
    """

    inclination: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def normal(self, point_ned: np.ndarray | None = None) -> np.ndarray:
        return np.array((-math.sin(self.inclination), 0.0, -math.cos(self.inclination)))

    def distance(self, point_ned: np.ndarray) -> float:
        return float(self.normal() @ (np.asarray(point_ned) - np.asarray(self.origin)))


class Obstacle(Protocol):
    """A fixed solid: ``ray`` gives the distance (m) along a unit ray to its surface, or None."""

    def ray(self, origin: np.ndarray, d: np.ndarray) -> float | None: ...


@dataclass(frozen=True)
class Sphere:
    center: tuple[float, float, float]
    radius: float

    def ray(self, origin: np.ndarray, d: np.ndarray) -> float | None:
        oc = np.asarray(origin, dtype=float) - np.asarray(self.center)
        b = float(oc @ d)
        k = float(oc @ oc) - self.radius * self.radius
        disc = b * b - k
        if k <= 0.0 or disc < 0.0:
            return None  # inside, or missed
        s = -b - math.sqrt(disc)
        return s if s >= 0.0 else None


def _in_depths(z: float, top: float, bottom: float | None) -> bool:
    return top <= z and (bottom is None or z <= bottom)


@dataclass(frozen=True)
class VerticalCylinder:
    center: tuple[float, float]  # north, east of the axis
    radius: float
    top: float = 0.0
    bottom: float | None = None

    def ray(self, origin: np.ndarray, d: np.ndarray) -> float | None:
        ox, oy = float(origin[0]) - self.center[0], float(origin[1]) - self.center[1]
        dx, dy = float(d[0]), float(d[1])
        a = dx * dx + dy * dy
        k = ox * ox + oy * oy - self.radius * self.radius
        if a < PARALLEL_EPS or k <= 0.0:
            return None  # a vertical ray never meets the side; inside, it sees nothing
        b = (ox * dx + oy * dy) / a
        disc = b * b - k / a
        if disc < 0.0:
            return None
        s = -b - math.sqrt(disc)
        if s < 0.0 or not _in_depths(float(origin[2]) + s * float(d[2]), self.top, self.bottom):
            return None
        return s


@dataclass(frozen=True)
class VerticalWall:
    start: tuple[float, float]  # north, east
    end: tuple[float, float]
    top: float = 0.0
    bottom: float | None = None

    def ray(self, origin: np.ndarray, d: np.ndarray) -> float | None:
        (n0, e0), (n1, e1) = self.start, self.end
        tx, ty = n1 - n0, e1 - e0
        length = math.hypot(tx, ty)
        tx, ty = tx / length, ty / length
        nx, ny = -ty, tx  # horizontal unit normal
        h = nx * (float(origin[0]) - n0) + ny * (float(origin[1]) - e0)
        den = nx * float(d[0]) + ny * float(d[1])
        if abs(den) < PARALLEL_EPS:
            return None
        s = -h / den
        if s < 0.0:
            return None
        px, py = float(origin[0]) + s * float(d[0]) - n0, float(origin[1]) + s * float(d[1]) - e0
        along = tx * px + ty * py
        if not 0.0 <= along <= length or not _in_depths(float(origin[2]) + s * float(d[2]), self.top, self.bottom):
            return None
        return s


def obstacle_from_spec(spec) -> Obstacle:
    """An obstacle from its mission entry (eaauvs._mission.SphereObstacle, CylinderObstacle, WallObstacle)."""
    if spec.type == "sphere":
        return Sphere(tuple(spec.center), spec.radius)
    if spec.type == "cylinder":
        return VerticalCylinder(tuple(spec.center), spec.radius, spec.top, spec.bottom)
    if spec.type == "wall":
        return VerticalWall(tuple(spec.start), tuple(spec.end), spec.top, spec.bottom)
    raise ValueError(f"unknown obstacle type {spec.type!r}; expected sphere, cylinder or wall")


class Environment:
    """Water, gravity, current (NED), disturbance and surfaces at simulated time t.

    The current flows *towards* ``direction`` (rad from north) at
    ``speed + variation_amplitude * sin(2 pi t / variation_period)`` m/s.
    The disturbance is the Searazor paper's: a low-frequency sinusoid plus
    Gaussian noise (N), held constant over each noise sample so that a
    step's Runge-Kutta stages see one value and runs are reproducible.
    """

    def __init__(
        self,
        *,
        salinity_psu: float = 35.0,
        temperature_c: float = 10.0,
        g: float = G,
        current_speed: float = 0.0,
        current_direction: float = 0.0,
        current_variation_amplitude: float = 0.0,
        current_variation_period: float = 600.0,
        disturbance_amplitude: float = 0.0,
        disturbance_frequency_hz: float = 0.1,
        disturbance_noise_std: float = 0.0,
        disturbance_noise_hz: float = 10.0,
        hull: HullSurface | None = None,
        bottom_depth: float | None = None,
        obstacles: tuple[Obstacle, ...] = (),
        rng: np.random.Generator | None = None,
    ) -> None:
        self.salinity_psu = salinity_psu
        self.temperature_c = temperature_c
        self.g = g
        self.rho = seawater_density(salinity_psu, temperature_c, 0.0)
        self._density_cache: dict[int, float] = {}
        self.current_speed = current_speed
        self.current_direction = current_direction
        self.current_variation_amplitude = current_variation_amplitude
        self.current_variation_period = current_variation_period
        self.disturbance_amplitude = disturbance_amplitude
        self.disturbance_frequency_hz = disturbance_frequency_hz
        self.disturbance_noise_std = disturbance_noise_std
        self.disturbance_noise_hz = disturbance_noise_hz
        self.hull = hull
        self.bottom_depth = bottom_depth
        self.obstacles = tuple(obstacles)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._noise_k = -1
        self._noise = 0.0
        self._cdir = np.array((math.cos(current_direction), math.sin(current_direction), 0.0))
        self._const_current = current_variation_amplitude == 0.0
        self._current = self._cdir * current_speed

    def density(self, depth: float) -> float:
        """Density (kg/m^3) at ``depth`` (m), with the pressure of the water column above.

        Evaluated on a 0.1 m grid and interpolated linearly (EOS-80 is smooth:
        the interpolation error is below 1e-6 kg/m^3), so it is cheap in a loop.
        """
        z = max(0.0, depth) * 10.0
        k = int(z)
        cache = self._density_cache
        lo = cache.get(k)
        if lo is None:
            lo = cache[k] = seawater_density(self.salinity_psu, self.temperature_c, k * 0.1 * self.rho * self.g / 1e5)
        hi = cache.get(k + 1)
        if hi is None:
            hi = cache[k + 1] = seawater_density(self.salinity_psu, self.temperature_c,
                                                 (k + 1) * 0.1 * self.rho * self.g / 1e5)
        return lo + (hi - lo) * (z - k)

    @property
    def constant_current(self) -> np.ndarray | None:
        """The current (NED, m/s) when it does not vary in time (``current_ned`` gives it at every t), else None."""
        return self._current if self._const_current else None

    def current_ned(self, t: float) -> np.ndarray:
        if self._const_current:
            return self._current
        speed = self.current_speed + self.current_variation_amplitude * math.sin(
            2.0 * math.pi * t / self.current_variation_period)
        return self._cdir * speed

    def disturbance(self, t: float) -> float:
        """The disturbance force (N) at time t."""
        value = self.disturbance_amplitude * math.sin(2.0 * math.pi * self.disturbance_frequency_hz * t)
        if self.disturbance_noise_std > 0.0:
            k = int(math.floor(t * self.disturbance_noise_hz + 1e-9))
            while self._noise_k < k:  # draw in order, whatever the query times
                self._noise = float(self._rng.normal(0.0, self.disturbance_noise_std))
                self._noise_k += 1
            value += self._noise
        return value

    def altitude(self, depth: float) -> float | None:
        return None if self.bottom_depth is None else self.bottom_depth - depth

    def ray_obstacles(self, origin: np.ndarray, d: np.ndarray) -> float | None:
        """Distance (m) along the unit ray ``origin + s d`` to the nearest obstacle, or None."""
        best = None
        for obstacle in self.obstacles:
            s = obstacle.ray(origin, d)
            if s is not None and (best is None or s < best):
                best = s
        return best

    @classmethod
    def from_spec(cls, spec, rng: np.random.Generator | None = None) -> "Environment":
        """Build from the mission's ``environment`` section (eaauvs._mission.EnvironmentSpec)."""
        hull = None
        if spec.hull is not None:
            hull = PlateHull(math.radians(spec.hull.inclination_deg), tuple(spec.hull.origin))
        c, d = spec.current, spec.disturbance
        return cls(
            salinity_psu=spec.water.salinity_psu, temperature_c=spec.water.temperature_c,
            current_speed=c.speed, current_direction=math.radians(c.direction_deg),
            current_variation_amplitude=c.variation_amplitude, current_variation_period=c.variation_period,
            disturbance_amplitude=d.amplitude, disturbance_frequency_hz=d.frequency_hz,
            disturbance_noise_std=d.noise_std, disturbance_noise_hz=d.noise_hz,
            hull=hull, bottom_depth=spec.bottom_depth,
            obstacles=tuple(obstacle_from_spec(o) for o in spec.obstacles), rng=rng,
        )
