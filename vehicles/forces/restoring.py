"""Gravity and buoyancy with CG and CB offsets (seed 000, Figure 5; Fossen 2021, eq. 4.6), with a free surface.

W = m g acts at r_g, B = rho g volume acts at r_b, both along NED z. In the
body frame the restoring force is f = R^T (0, 0, W - B) and the moment
r_g x (R^T (0,0,W)) - r_b x (R^T (0,0,B)).

**Free surface.** Near the surface (NED z = 0, z down) only the submerged
part of the hull displaces water, so B(z) = B f(z), with f the submerged
fraction of the hull's displaced volume when the body origin is at depth z.
A hull of height H is taken as a prism whose cross-section is

- a circle of diameter H (a slender hull of revolution, the torpedo or the
  REMUS 100: a horizontal cylinder, so f is the area of the circular
  segment below the surface over the circle's area): with h = z + H/2 the
  submerged height of the section and c = (H/2 - h) / (H/2),
  f = (acos(c) - c sqrt(1 - c^2)) / pi;
- a rectangle of height H (a box-like frame, the OpenROV): f = h / H.

f = 1 for z >= H/2 (fully submerged: B * f is then exactly the deep value, so
every deep result is unchanged) and f = 0 for z <= -H/2. The
section's centre is the body origin. Simplifications, each small for a
vehicle that floats on an even keel:

- the immersion is that of the origin's depth alone: heel and trim do not
  change it, so a floating hull has no waterplane restoring moment, only the
  CG-CB one of the deep vehicle;
- the buoyancy keeps acting at the nominal CB r_b (the centroid of the
  submerged segment lies below it, moving towards the keel as the hull
  emerges; on an even keel that point stays on the vertical through the CB,
  so the simplification changes no moment there, only the righting arm of a
  floating hull that heels or trims);
- the added mass and the damping keep their deep values (near the surface
  a cylinder's heave added mass falls to about half, and wave-making adds
  radiation damping): they change how a floating vehicle settles, not where;
- the surface is flat (no waves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
from eaauvs.kinematics import njit  # numba's, with the cache that notices edited dependencies

from eaauvs import Contributor, Environment, PlantState

__all__ = ["Restoring", "FreeSurface", "submerged_fraction", "restoring_force", "restoring_add", "SECTION_CODES"]

# The section codes the kernels take (a float, so that they pack with the other constants): 0 no free surface.
NO_SURFACE, CIRCLE, BOX = 0.0, 1.0, 2.0
SECTION_CODES = {"circle": CIRCLE, "box": BOX}


@njit(cache=True)
def submerged_fraction(z: float, height: float, section: float) -> float:
    """f(z): the submerged fraction of the hull's volume with its centre at depth ``z`` (NED, m).

    ``height`` (m) is the hull's height H, ``section`` its cross-section's code (CIRCLE, BOX; NO_SURFACE:
    always 1). f = 1 exactly from z = H/2 down.
    """
    if section == NO_SURFACE:
        return 1.0
    h = z + 0.5 * height  # the submerged height of the section
    if h >= height:
        return 1.0
    if h <= 0.0:
        return 0.0
    if section == BOX:
        return h / height
    radius = 0.5 * height
    c = (radius - h) / radius  # the cosine of the half-angle the waterline subtends at the centre
    s = 1.0 - c * c
    if s < 0.0:
        s = 0.0
    return (math.acos(c) - c * math.sqrt(s)) / math.pi


@njit(cache=True)
def restoring_add(r: np.ndarray, z: float, weight: float, buoyancy: float, r_g: np.ndarray, r_b: np.ndarray,
                  height: float, section: float, tau: np.ndarray) -> None:
    """tau += the restoring force: W at r_g, ``buoyancy`` (fully submerged) times the submerged fraction f(z)
    at r_b (deeper than H/2, f = 1.0 exactly, so B * f is B). The fused kernels add it into their sum."""
    b = buoyancy * submerged_fraction(z, height, section)
    d0, d1, d2 = r[2, 0], r[2, 1], r[2, 2]  # NED z expressed in the body frame: R^T e_z
    w0, w1, w2 = weight * d0, weight * d1, weight * d2
    b0, b1, b2 = -b * d0, -b * d1, -b * d2
    g0, g1, g2 = r_g[0], r_g[1], r_g[2]
    c0, c1, c2 = r_b[0], r_b[1], r_b[2]
    tau[0] += w0 + b0
    tau[1] += w1 + b1
    tau[2] += w2 + b2
    # r_g x f_W + r_b x f_B, element by element (what np.cross computes, without its temporaries)
    tau[3] += (g1 * w2 - g2 * w1) + (c1 * b2 - c2 * b1)
    tau[4] += (g2 * w0 - g0 * w2) + (c2 * b0 - c0 * b2)
    tau[5] += (g0 * w1 - g1 * w0) + (c0 * b1 - c1 * b0)


@njit(cache=True)
def restoring_force(r: np.ndarray, z: float, weight: float, buoyancy: float, r_g: np.ndarray, r_b: np.ndarray,
                    height: float, section: float) -> np.ndarray:
    """:meth:`Restoring.force`: :func:`restoring_add` on zeros."""
    out = np.zeros(6)
    restoring_add(r, z, weight, buoyancy, r_g, r_b, height, section, out)
    return out


@dataclass(frozen=True)
class FreeSurface:
    """The hull as the free surface sees it: its height (m) and the shape of its cross-section."""

    height: float
    section: Literal["circle", "box"] = "circle"

    def __post_init__(self) -> None:
        if not self.height > 0.0:
            raise ValueError(f"the hull's height must be positive, not {self.height!r} m")
        if self.section not in SECTION_CODES:
            raise ValueError(f"section must be one of {sorted(SECTION_CODES)}, not {self.section!r}")


class Restoring(Contributor):
    """``mass`` (kg), ``volume`` (m^3, displaced), ``r_g``/``r_b`` (m, body frame), ``surface`` (the free surface).

    With ``volume=None`` the vehicle is neutrally buoyant in the environment's
    surface water (B = W) when fully submerged. With ``surface=None`` it is
    fully buoyant at any depth (no free surface).
    """

    name = "restoring"

    def __init__(self, mass: float, r_g: Sequence[float], r_b: Sequence[float], volume: float | None = None,
                 pressure_dependent: bool = False, surface: FreeSurface | None = None) -> None:
        self.mass = float(mass)
        self.volume = volume
        self.r_g = np.asarray(r_g, dtype=float)
        self.r_b = np.asarray(r_b, dtype=float)
        self.pressure_dependent = pressure_dependent
        self.surface = surface
        # what the kernels take: the hull's height (m) and its section's code (NO_SURFACE: no free surface)
        self.hull_height = surface.height if surface is not None else 0.0
        self.section = SECTION_CODES[surface.section] if surface is not None else NO_SURFACE

    def buoyancy(self, env: Environment, depth: float) -> float:
        """B of the fully submerged hull, N (the free surface's fraction is applied in :meth:`force`)."""
        if self.volume is None:
            return self.mass * env.g
        rho = env.density(depth) if self.pressure_dependent else env.rho
        return rho * env.g * self.volume

    def fraction(self, z: float) -> float:
        """The submerged fraction f(z) with the origin at depth ``z`` (1 without a free surface)."""
        return submerged_fraction(z, self.hull_height, self.section)

    def force(self, state: PlantState, inputs: dict[str, float], env: Environment) -> np.ndarray:
        z = state.depth
        return restoring_force(state.R, z, self.mass * env.g, self.buoyancy(env, z), self.r_g, self.r_b,
                               self.hull_height, self.section)
