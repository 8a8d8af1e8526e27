"""Sensor models: each samples the plant state at its own rate, with noise and injectable faults."""

from eaauvs import FAULT_TYPES, Sensor, SensorParams, build_sensors  # the base, re-exported for the built-ins
from .camera import Camera, CameraParams
from .dvl import Dvl, DvlParams
from .encoders import EncoderParams, WheelEncoders
from .imu import Imu, ImuParams
from .ins import Ins, InsParams
from .power import Battery, BatteryParams, InternalPressure, LeakDetector, power_sensors
from .pressure import PressureParams, PressureSensor
from .sonar import FORWARD_SONAR, Sonar, SonarParams, forward_sonar

__all__ = [
    "FAULT_TYPES", "FORWARD_SONAR", "Battery", "BatteryParams", "Camera", "CameraParams", "Dvl", "DvlParams", "EncoderParams",
    "Imu", "ImuParams", "Ins", "InsParams", "InternalPressure", "LeakDetector", "PressureParams", "PressureSensor",
    "Sensor", "SensorParams", "Sonar", "SonarParams", "WheelEncoders", "build_sensors", "forward_sonar",
    "power_sensors",
]
