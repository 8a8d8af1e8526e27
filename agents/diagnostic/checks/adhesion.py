"""``danger.adhesion`` (latched, critical): a hull crawler's wheels leave the hull. The wheel axis' height over
the hull, from a hull-range sonar representation (kind ``range``) and the chassis angle (``hull_attitude``),
grows beyond the height learned while attached by ``adhesion_margin_m``."""

from __future__ import annotations

import math
from typing import Callable

from eaauvs import Representation

from ..alarm import Alarm
from ..params import DiagnosticParams
from ..values import extract
from .base import Check, Evidence, Findings

__all__ = ["AdhesionCheck"]

THETA_MAX_AGE = 1.0  # s: an older chassis angle does not describe the chassis at a range sample


class AdhesionCheck(Check):
    kinds = frozenset({"range", "hull_attitude"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm]) -> None:
        self.p = p
        self.alarm = make_alarm("danger.adhesion", "hull adhesion", p.adhesion_persist, math.inf,
                                severity="critical", clear_event="")
        self.hull_range: list[float] = []  # the attached axle height, learned from the first samples
        self.hull_theta: tuple[float, float] | None = None  # (t, theta_surface) from hull_attitude
        self.hull_range_t0: float | None = None

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        if rep.kind == "range":  # a sonar looking at the hull (altitude-from-sonar, kind: range)
            return self._range(t, extract(rep.value, "range") if rep.valid else None)
        theta = extract(rep.value, "theta_surface")
        if rep.valid and theta is not None:
            self.hull_theta = (t, theta)
        return ()

    def _range(self, t: float, hull_range: float | None) -> Findings:
        """The wheel axis' height over the hull against the attached height plus the margin.

        The sonar at body (x_s, 0, z_s) looking along body z sees the plate at
        rho = (h + x_s sin theta - z_s cos theta) / cos theta (hull-attitude's geometry), so
        h = rho cos theta - x_s sin theta + z_s cos theta: a chassis that lifts its nose on purpose
        (theta_surface from ``hull_attitude``, 0 without one) lengthens the range but not h.
        """
        if hull_range is None:
            return ()
        p = self.p
        theta = 0.0
        if self.hull_theta is not None and t - self.hull_theta[0] <= THETA_MAX_AGE:
            theta = self.hull_theta[1]
        x_s, _, z_s = p.hull_sonar_position_m
        c, s_ = math.cos(theta), math.sin(theta)
        height = hull_range * c - x_s * s_ + z_s * c
        if self.hull_range_t0 is None:
            self.hull_range_t0 = t
        if t - self.hull_range_t0 <= p.adhesion_learn_s:
            self.hull_range.append(height)
            return ()
        attached = sorted(self.hull_range)[len(self.hull_range) // 2] if self.hull_range else height
        return (Evidence(self.alarm, t, height > attached + p.adhesion_margin_m, {
            "hull_range_m": hull_range, "axle_height_m": height, "attached_height_m": attached,
            "theta_surface_rad": theta}),)
