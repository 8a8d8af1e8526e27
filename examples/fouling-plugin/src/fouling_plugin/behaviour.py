"""Slow down over fouling: a behaviour that lowers the hull speed while the crawler crosses a fouled patch.

A crawler that inspects or cleans a hull goes slowly over fouling: its camera
needs the time to image it, a brush to clean it, and its wheels grip worse
on it. This behaviour runs beside the one that steers (``follow-seam``, say)
at a higher priority, and proposes only ``hull_speed`` (m/s along the hull):
``slow_speed`` from the first fouled view until the patch is behind the
body, nothing otherwise, so the steering behaviour's own speed stands.

A view is fouled when the best ``fouling`` representation's ``coverage``
reaches ``coverage_threshold`` and its confidence reaches ``min_confidence``:
a dark or noisy frame, whose confidence the detector does not earn, slows
nothing and clears nothing. The camera looks ahead of the body, so the patch
leaves the view before the body has crossed it: the behaviour keeps slow
until the odometer (``odometry.distance``, m) has gone ``clear_distance_m``
past the last fouled view, or, without odometry, for ``clear_after_s``. Each
change is an event: ``fouling.slowing``, then ``fouling.cleared``.

It is always eligible (``min_score = 0``): without a fouling estimate it
proposes nothing, and the others carry on. It never completes; its task's
``until`` ends it.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from pydantic import Field, PositiveFloat

from eaauvs import RUNNING, Behaviour, BehaviourContext, Params, Status

from .detector import KIND

__all__ = ["SlowOverFouling", "SlowOverFoulingParams"]


class SlowOverFoulingParams(Params):
    slow_speed: float = Field(0.05, ge=0.0, description="m/s along the hull over fouling")
    coverage_threshold: float = Field(0.05, gt=0.0, le=1.0, description="fouled fraction of the view that counts")
    min_confidence: float = Field(0.2, ge=0.0, le=1.0, description="of the fouling representation, to act on it")
    clear_distance_m: PositiveFloat = Field(0.4, description="m on the odometer past the last fouled view before "
                                                             "full speed again: the camera's look-ahead plus the "
                                                             "body's length behind it")
    clear_after_s: PositiveFloat = Field(8.0, description="s past the last fouled view, without odometry")


class SlowOverFouling(Behaviour):
    """Proposes a slow hull speed from a trusted fouled view until the body has crossed the patch."""

    Params = SlowOverFoulingParams
    uses = {KIND: 1.0, "odometry": 0.3}
    proposes = ("hull_speed",)
    min_score: ClassVar[float | None] = 0.0

    def __init__(self, ctx: BehaviourContext, params: Any) -> None:
        super().__init__(ctx, params)
        self.slowing = False
        self.last_fouled_t = -math.inf
        self.last_fouled_distance: float | None = None

    def _fouled(self) -> float | None:
        """The coverage of a trusted fouled view, or None."""
        p = self.params
        rep = self.ctx.best(KIND)
        if rep is None or rep.confidence < p.min_confidence:
            return None
        coverage = rep.value.get("coverage")
        return float(coverage) if isinstance(coverage, (int, float)) and coverage >= p.coverage_threshold else None

    def propose(self) -> dict[str, float]:
        p = self.params
        now = self.ctx.now()
        distance = self.ctx.value("odometry", "distance")
        coverage = self._fouled()
        if coverage is not None:
            self.last_fouled_t, self.last_fouled_distance = now, distance
            if not self.slowing:
                self.slowing = True
                self.ctx.event("fouling.slowing", f"fouling covers {coverage:.0%} of the view: {p.slow_speed:g} m/s",
                               coverage=coverage)
        elif self.slowing:
            if distance is not None and self.last_fouled_distance is not None:
                crossed = distance - self.last_fouled_distance >= p.clear_distance_m
            else:
                crossed = now - self.last_fouled_t >= p.clear_after_s
            if crossed:
                self.slowing = False
                self.ctx.event("fouling.cleared", "past the fouling: full speed again")
        return {"hull_speed": p.slow_speed} if self.slowing else {}

    def status(self) -> Status:
        return RUNNING
