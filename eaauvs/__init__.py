"""EAAUVS: a hybrid multi-agent control architecture for autonomous underwater vehicles.

Agents are asyncio tasks that meet only on a typed Zenoh bus and share a
replicated database of representations with confidence.
"""

from .agent import Agent, AgentContext, AgentStats, NoParams, Params, Vehicle
from .bus import Bus, Subscription
from .clock import Clock, SimClock, WallClock
from .errors import BusError, ClockError, EaauvsError, MissionError, NetworkError, PluginError
from .messages import (
    AcquisitionContext,
    Acknowledge,
    ActiveBehaviours,
    ActuatorCommand,
    Control,
    Counter,
    Decision,
    Event,
    Health,
    Message,
    Prediction,
    ProcessReport,
    Representation,
    SafetyState,
    ScalarSample,
    Setpoint,
    Truth,
    Validity,
)
from .mission import Mission, load_mission
from .registry import Plugin, Registry
from .representations import RepresentationDB
from .runtime import MissionResult, Runtime, run_mission

__version__ = "0.1.0"

__all__ = [
    "Acknowledge", "Decision", "SafetyState", "Setpoint",
    "AcquisitionContext", "ActiveBehaviours", "ActuatorCommand", "Control", "Prediction", "ProcessReport", "Agent", "AgentContext", "AgentStats", "Bus", "BusError",
    "Clock", "ClockError", "Counter", "EaauvsError", "Event", "Health", "Message", "Mission", "MissionError",
    "MissionResult", "NetworkError", "NoParams", "Params", "Plugin", "PluginError", "Registry",
    "Representation", "RepresentationDB", "Runtime", "ScalarSample", "SimClock", "Subscription", "Truth",
    "Validity", "Vehicle", "WallClock", "load_mission", "run_mission",
]
