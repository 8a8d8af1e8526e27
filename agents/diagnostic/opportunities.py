"""Opportunities: info events, one per transition, for what a behaviour can use again or newly, each with a
sentence and data.

- ``opportunity.bottom_lock``: the DVL's bottom lock is back and trusted (the ``dvl.no_bottom_lock`` alarm has
  cleared): navigation can dead-reckon on the velocity over ground again (data: unusable_for_s);
- ``opportunity.camera_usable``: every camera alarm (dark, low contrast, incoherent, motion) has cleared:
  camera behaviours such as seam following can resume (data: unusable_for_s, brightness, contrast);
- ``opportunity.hull_edges_in_view``: lit frames have shown hull lines for ``in_view_persist`` s after none for
  ``out_of_view_s`` s (or since the start); dark frames do not count either way (data: count, dominant_angle,
  lateral_offset_px, confidence, source).
"""

from __future__ import annotations

from typing import Any, Iterator

from eaauvs import Persistence, Representation

from .alarm import Alarm
from .checks.base import Check, Findings, Note
from .checks.lighting import LightingCheck
from .params import DiagnosticParams
from .values import extract, json_safe

__all__ = ["Opportunities"]


class Opportunities(Check):
    """Observes ``hull_edges`` for the edges coming into view; announces after the alarms are reconciled."""

    kinds = frozenset({"hull_edges"})

    def __init__(self, p: DiagnosticParams, lock: Alarm, lighting: LightingCheck,
                 camera_alarms: tuple[Alarm, ...]) -> None:
        self.p = p
        self.lock = lock
        self.lighting = lighting
        self.camera_alarms = camera_alarms
        self.unusable: dict[str, float] = {}  # what -> since when it was unusable
        self.in_view = Persistence(on=p.in_view_persist, off=p.out_of_view_s)
        self.edges_seen: dict[str, Any] = {}

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        """Hull edges in view: judged on lit frames only (a dark spell is the camera's, not the view's)."""
        p, value = self.p, rep.value
        b = extract(value, "brightness")
        brightness = None if b is None else b / p.full_scale_dn
        if brightness is not None and brightness >= p.dark_level:
            dominant = extract(value, "dominant_angle") if rep.valid else None
            count = extract(value, "count") or 0.0
            was = self.in_view.active
            if self.in_view.update(t, rep.valid and count >= 1) and not was:
                self.edges_seen = {"count": int(count), "dominant_angle": dominant, "confidence": rep.confidence,
                                   "lateral_offset_px": extract(value, "lateral_offset_px"), "source": rep.source}
        return ()

    def announce(self, now: float) -> Iterator[Note]:
        """The transitions since the last step, once the alarms' transitions are reported."""
        states = {"bottom_lock": self.lock.reported, "camera": any(a.reported for a in self.camera_alarms)}
        for what, bad in states.items():
            since = self.unusable.get(what)
            if bad and since is None:
                self.unusable[what] = now
            elif not bad and since is not None:
                del self.unusable[what]
                if what == "bottom_lock":
                    yield Note("opportunity.bottom_lock", f"DVL bottom lock regained and trusted after "
                               f"{now - since:.1f} s: navigation can dead-reckon on the velocity over ground again",
                               {"unusable_for_s": now - since, "velocity_kind": "velocity"})
                else:
                    c = self.lighting
                    yield Note("opportunity.camera_usable", f"the camera is usable again after {now - since:.1f} s "
                               "(lit, contrasted, coherent, moving with the vehicle): camera behaviours such as "
                               "seam following can resume", {"unusable_for_s": now - since,
                                                             "brightness": json_safe(c.brightness),
                                                             "contrast": json_safe(c.contrast)})
        if self.edges_seen:
            seen, self.edges_seen = self.edges_seen, {}
            yield Note("opportunity.hull_edges_in_view", f"hull edges in view: {seen['count']} line(s) seen for "
                       f"{self.p.in_view_persist:g} s; a behaviour can start following the seams",
                       {k: json_safe(v) for k, v in seen.items()})
