"""EAAUVS: a hybrid multi-agent control architecture for autonomous underwater vehicles.

Agents are asyncio tasks that meet only on a typed Zenoh bus and share a
replicated database of representations with confidence.

The names in ``__all__`` are the public API, listed in ``docs/plugins.md``
and versioned semantically: what a plug-in (an agent, a behaviour, a vehicle)
needs, and what a program needs to run a mission. A plug-in imports them from
``eaauvs`` alone; everything else is internal and may change in any release.
Importing ``eaauvs`` loads neither OpenCV, numba nor the simulated plants.
"""

from .action import ActionAgent, ActionParams, SetpointRange
from .agent import Agent, AgentContext, AgentStats, NoParams, Params, Vehicle
from .behaviour import RUNNING, Behaviour, BehaviourContext, Dwell, PredictionSpec, Status
from .bus import Bus, Subscription
from .clock import Clock, SimClock, WallClock
from .control import PID, PIDGains, RateLimiter, RateLoop
from .errors import BusError, ClockError, EaauvsError, MissionError, NetworkError, PluginError
from .messages import (
    AcquisitionContext,
    Acknowledge,
    ActiveBehaviours,
    ActuatorCommand,
    CandidateScore,
    Control,
    Counter,  # a benchmark message: importable for the benchmarks, not part of the public API
    Decision,
    Event,
    Health,
    Message,
    Prediction,
    ProcessReport,
    Representation,
    SafetyLevel,
    SafetyState,
    ScalarSample,
    Setpoint,
    Severity,
    Truth,
    Validity,
    make_context,
)
from .mission import Mission, load_mission
from .perception import PerceptionAgent, PerceptionParams, acquisition_context
from .physics import G, P_ATM_PA, rotation_zyx, seawater_density
from .registry import Plugin, Registry
from .representations import RepresentationDB
from .runtime import MissionResult, Runtime, run_mission
from .sensor_messages import (
    SENSOR_MESSAGES,
    BatterySample,
    CameraFrame,
    DvlSample,
    EncoderSample,
    ImuSample,
    InsSample,
    InternalPressureSample,
    LeakSample,
    PressureSample,
    SonarSample,
)

__version__ = "0.1.0"

__all__ = [
    # agents and their context
    "Agent", "AgentContext", "AgentStats", "Params", "NoParams",
    "PerceptionAgent", "PerceptionParams",
    "ActionAgent", "ActionParams", "SetpointRange",
    # behaviours
    "Behaviour", "BehaviourContext", "Status", "RUNNING", "PredictionSpec", "Dwell",
    # vehicles
    "Vehicle",
    # controllers (the thrust allocator is loaded when first named: it needs scipy)
    "PID", "PIDGains", "RateLimiter", "RateLoop", "ThrustAllocator", "Allocation",
    # physics
    "G", "P_ATM_PA", "seawater_density", "rotation_zyx",
    # messages
    "Message", "Severity", "Event", "AcquisitionContext", "acquisition_context", "make_context", "Representation", "Validity", "Health",
    "ActuatorCommand", "ScalarSample", "Truth", "Control", "ProcessReport", "Prediction", "ActiveBehaviours",
    "Setpoint", "SafetyLevel", "SafetyState", "Acknowledge", "CandidateScore", "Decision",
    # sensor samples
    "ImuSample", "PressureSample", "DvlSample", "SonarSample", "EncoderSample", "BatterySample", "LeakSample",
    "InternalPressureSample", "InsSample", "CameraFrame", "SENSOR_MESSAGES",
    # the bus, the clocks, the representation database
    "Bus", "Subscription", "Clock", "SimClock", "WallClock", "RepresentationDB",
    # missions, plug-ins, running
    "Mission", "load_mission", "Plugin", "Registry", "Runtime", "MissionResult", "run_mission",
    # errors
    "EaauvsError", "MissionError", "PluginError", "NetworkError", "BusError", "ClockError",
]

_LAZY = {"ThrustAllocator": "eaauvs.control.allocation", "Allocation": "eaauvs.control.allocation"}


def __getattr__(name: str) -> object:
    """Public names whose modules are heavy to import (scipy): loaded on first use."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'eaauvs' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
