"""A worked EAAUVS plug-in: a fouling-patch detector on the hull camera, and a behaviour that slows over fouling.

``fouling-detector`` (``eaauvs.agents``): :class:`FoulingDetector`, OpenCV on
each camera frame, writes ``fouling`` representations with a confidence it
earns from the frame. ``slow-over-fouling`` (``eaauvs.behaviours``):
:class:`SlowOverFouling` proposes a slow hull speed while the view is fouled.
"""

from .behaviour import SlowOverFouling, SlowOverFoulingParams
from .detector import KIND, FoulingDetector, FoulingDetectorParams, FoulingPipeline, FoulingResult

__all__ = ["FoulingDetector", "FoulingDetectorParams", "FoulingPipeline", "FoulingResult", "KIND",
           "SlowOverFouling", "SlowOverFoulingParams"]
