"""Sensor models: each samples the plant state at its own rate, with noise and injectable faults."""

from .base import FAULT_TYPES, Sensor, SensorParams, build_sensors

__all__ = ["FAULT_TYPES", "Sensor", "SensorParams", "build_sensors"]
