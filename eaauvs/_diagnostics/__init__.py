"""Fault detectors for representation streams, used by the diagnostic agent."""

from .detectors import Cusum, Persistence, SpikeGate, StuckDetector, TimeoutDetector

__all__ = ["Cusum", "Persistence", "SpikeGate", "StuckDetector", "TimeoutDetector"]
