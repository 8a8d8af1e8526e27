"""The camera's lighting, contrast and temporal coherence: ``camera.dark`` (the mean level below ``dark_level``
of full scale), ``camera.low_contrast`` and ``sensor.inconsistent`` (the coherence of ``hull_edges`` below
``min_coherence``, unless the vehicle turns faster than ``coherence_max_turn_rate``).

Fed per frame from ``hull_edges`` (brightness in DN, edge contrast in 1/px, coherence) or, while none
arrives, from the raw frames (mean and standard deviation of a subsampled image, fractions of full scale).
"""

from __future__ import annotations

from collections import deque
from typing import Any, Callable

from eaauvs import CameraFrame, Representation

from ..alarm import Alarm, Target
from ..own_motion import OwnMotion
from ..params import DiagnosticParams
from ..values import extract
from .base import Check, Evidence, Findings

__all__ = ["LightingCheck", "FRAME_STEP"]

FRAME_STEP = 4  # pixels: the frame fallback reads every 4th row and column
LOW_CONTRAST_TRUST = 0.5  # the largest trust in hull_edges while the contrast is too low


class LightingCheck(Check):
    kinds = frozenset({"hull_edges"})
    roles = frozenset({"camera"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm],
                 targets: Callable[[str], Callable[[], tuple[Target, ...]]], motion: OwnMotion,
                 rep_fresh: Callable[[str, float], bool]) -> None:
        self.p = p
        self.motion = motion
        self.rep_fresh = rep_fresh
        self.frames: deque[CameraFrame] = deque(maxlen=10)
        self.brightness: float | None = None  # of the last frame, a fraction of full scale
        self.contrast: float | None = None
        self.coherence: float | None = None
        self.dark = make_alarm("camera.dark", "camera", p.dark_persist, 5.0, targets=targets("camera"))
        self.low_contrast = make_alarm("camera.low_contrast", "camera", p.contrast_persist, 5.0)
        self.incoherent = make_alarm("sensor.inconsistent", "camera coherence", p.coherence_persist, 5.0,
                                     targets=targets("camera"))

    @property
    def alarms(self) -> tuple[Alarm, Alarm, Alarm]:
        return self.dark, self.low_contrast, self.incoherent

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        p, value = self.p, rep.value
        b = extract(value, "brightness")
        brightness = None if b is None else b / p.full_scale_dn
        return self._frame(t, brightness, extract(value, "contrast"), p.min_edge_contrast,
                           extract(value, "coherence"))

    def on_sample(self, role: str, name: str, arrival: float, sample: Any) -> Findings:
        if not self.rep_fresh("hull_edges", arrival):
            self.frames.append(sample)
        return ()

    def tick(self, now: float) -> Findings:
        """The raw-frame fallback: mean and spread of a subsampled image, while no hull_edges arrives."""
        while self.frames:
            frame = self.frames.popleft()
            try:
                img = frame.decode()[::FRAME_STEP, ::FRAME_STEP]
            except ValueError:
                yield from self._frame(frame.t, 0.0, 0.0, 1.0, None)  # an undecodable frame shows nothing
                continue
            scale = self.p.full_scale_dn
            yield from self._frame(frame.t, float(img.mean()) / scale, float(img.std()) / scale,
                                   self.p.min_contrast, None)

    def _frame(self, t: float, brightness: float | None, contrast: float | None, min_contrast: float,
               coherence: float | None) -> tuple[Evidence, Evidence, Evidence]:
        """(dark, low contrast, incoherent) for one frame; ``contrast`` and ``min_contrast`` in one unit."""
        self.brightness, self.contrast, self.coherence = brightness, contrast, coherence
        dark = brightness is not None and brightness < self.p.dark_level
        low = not dark and contrast is not None and contrast < min_contrast
        incoherent = not dark and coherence is not None and coherence < self.p.min_coherence
        gyro_r = self.motion.gyro_r
        turning = gyro_r and abs(gyro_r[-1][1]) > self.p.coherence_max_turn_rate
        detail = {"brightness": brightness, "contrast": contrast, "coherence": coherence}
        return (Evidence(self.dark, t, dark, detail), Evidence(self.low_contrast, t, low, detail),
                Evidence(self.incoherent, t, incoherent and not turning, detail))

    def trust(self, kind: str, source: str, sensor: str | None) -> float:
        return LOW_CONTRAST_TRUST if kind == "hull_edges" and self.low_contrast.active else 1.0
