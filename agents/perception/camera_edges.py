"""The ``camera-edges`` perception agent: each :class:`~eaauvs._sensor_messages.CameraFrame` on
``sensor/camera`` becomes a ``hull_edges`` representation, its value and confidence from the edge pipeline
(:mod:`agents.perception.edge_pipeline`, where the value's fields and the confidence's factors are described).

The acquisition context is the frame's time plus, if the database has them
(latest valid, no older than ``context_max_age_s``), the position of a
``navigation`` representation, the attitude of an ``attitude`` one and the
depth of a ``depth`` one.

A frame that cannot be decoded is discarded and counted, with a ``sensor.undecodable`` warning at most
once a second.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from eaauvs import AcquisitionContext
from eaauvs import CameraFrame, PerceptionAgent, make_context

from agents.perception.edge_pipeline import CameraEdgesParams, EdgePipeline

__all__ = ["CameraEdges", "CameraEdgesParams", "EdgePipeline"]

KIND = "hull_edges"


class CameraEdges(PerceptionAgent[CameraEdgesParams]):
    """Seams, butts and welds of the hull as lines in the camera image ('hull_edges')."""

    Params = CameraEdgesParams
    kinds: ClassVar[tuple[str, ...]] = (KIND,)
    sensor: ClassVar[str] = "camera"
    sample_model = CameraFrame
    cost_s: ClassVar[float] = 1.25e-3  # s per 320x240 frame on one core: the median of bench/bench_perception.py

    async def prepare(self) -> None:
        self.pipeline = EdgePipeline(self.params)
        self._last_decode_warning = -math.inf

    def on_sample(self, sample: CameraFrame) -> None:
        try:
            img = sample.decode()
        except ValueError as exc:
            self.discarded += 1
            self._window_discarded += 1
            now = self.ctx.now()
            if now - self._last_decode_warning >= 1.0:
                self._last_decode_warning = now
                self.ctx.event("sensor.undecodable", f"{self.ctx.name}: {exc}; {self.discarded} discarded so far",
                               "warning", agent=self.ctx.name)
            return
        r = self.pipeline.evaluate(img, sample.t, sample.cx, sample.cy, sample.lights_level)
        self.ctx.represent(KIND, r.value, r.confidence, self._context(sample.t), valid=r.valid, reason=r.reason)

    def _context(self, t: float) -> AcquisitionContext:
        """The frame's time, with position, attitude and depth from the latest valid representations."""
        reps = self.ctx.reps
        max_age = self.params.context_max_age_s
        found: dict[str, Any] = {}

        def fresh(kind: str) -> Any:
            rep = reps.latest(kind, valid_only=True)
            return rep if rep is not None and abs(t - rep.stamp) <= max_age else None

        nav = fresh("navigation")
        if nav is not None:
            pos = nav.context.position or _vec3(nav.value.get("position"))
            if pos is not None:
                found["position"] = pos
            if nav.context.attitude is not None:
                found["attitude"] = nav.context.attitude
            if nav.context.depth is not None:
                found["depth"] = nav.context.depth
        att = fresh("attitude")
        if att is not None:
            v = att.value
            euler = _vec3([v.get("phi"), v.get("theta"), v.get("psi")]) or att.context.attitude
            if euler is not None:
                found["attitude"] = euler
        dep = fresh("depth")
        if dep is not None:
            d = dep.value.get("depth")
            if isinstance(d, (int, float)) and math.isfinite(d):
                found["depth"] = float(d)
            elif dep.context.depth is not None:
                found["depth"] = dep.context.depth
        if "depth" not in found and "position" in found:
            found["depth"] = found["position"][2]
        return make_context(t, **found)  # AcquisitionContext(stamp=t, **found), validated


def _vec3(v: Any) -> tuple[float, float, float] | None:
    if isinstance(v, (list, tuple)) and len(v) == 3 and all(
            isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in v):
        return (float(v[0]), float(v[1]), float(v[2]))
    return None

