"""EAAUVS: a hybrid multi-agent control architecture for autonomous underwater vehicles.

Agents are asyncio tasks that meet only on a typed Zenoh bus and share a
replicated database of representations with confidence.

The names in ``__all__`` are the public API, listed in ``docs/plugins.md``
and versioned semantically: what a plug-in (an agent, a behaviour, a vehicle)
needs, and what a program needs to run a mission. A plug-in imports them from
``eaauvs`` alone; everything else is internal and may change in any release.

Importing ``eaauvs`` is cheap: each public name's module is imported when
the name is first used (PEP 562's module ``__getattr__``), so ``eaauvs
--help`` loads no pydantic, numpy or Zenoh, and a plug-in that needs
``Agent`` does not load the runtime. Nothing here loads OpenCV, numba or the
simulated plants: the plant base and the rigid body load their numba kernels
(:mod:`eaauvs.kinematics`, a public submodule) when a body is built.
"""

from __future__ import annotations

import importlib as _importlib
from typing import TYPE_CHECKING


__version__ = "0.1.0"

__all__ = [
    # agents and their context
    "Agent", "AgentContext", "AgentStats", "Params", "NoParams",
    "PerceptionAgent", "PerceptionParams",
    "ActionAgent", "ActionParams", "SetpointRange",
    # behaviours
    "Behaviour", "BehaviourContext", "Status", "RUNNING", "PredictionSpec", "Dwell",
    # vehicles: the base, the simulated plant, its rigid body, force contributors, environment and sensors
    "Vehicle", "Plant", "PlantParams", "InitialState", "ActuatorSpec",
    "RigidBody", "PlantState", "ForceContributor", "Contributor", "STATE_SIZE", "initial_state", "rk4_increment",
    "Environment", "HullSurface", "PlateHull", "Obstacle", "Sphere", "VerticalCylinder", "VerticalWall",
    "Sensor", "SensorParams", "ActiveFault", "NormalStream", "FAULT_TYPES", "build_sensors",
    # controllers
    "PID", "PIDGains", "RateLimiter", "RateLoop", "ThrustAllocator", "Allocation",
    # physics
    "G", "P_ATM_PA", "seawater_density", "rotation_zyx",
    # messages
    "Message", "Severity", "Event", "AcquisitionContext", "acquisition_context", "make_context", "make_setpoint",
    "make_prediction", "Representation", "Validity", "Health",
    "ActuatorCommand", "ScalarSample", "Truth", "Control", "ProcessReport", "Prediction", "ActiveBehaviours",
    "Setpoint", "SafetyLevel", "SAFETY_LEVELS", "SEVERITY_ORDER", "SafetyState", "Acknowledge", "CandidateScore",
    "Decision", "OperatorReply", "SignedCommand", "make_truth",
    # sensor samples
    "ImuSample", "PressureSample", "DvlSample", "SonarSample", "EncoderSample", "BatterySample", "LeakSample",
    "InternalPressureSample", "InsSample", "CameraFrame", "SENSOR_MESSAGES",
    "make_imu_sample", "make_pressure_sample", "make_dvl_sample", "make_sonar_sample", "make_encoder_sample",
    "make_battery_sample", "make_leak_sample", "make_internal_pressure_sample", "make_ins_sample",
    # fault detectors for streams of values
    "Cusum", "Persistence", "SpikeGate", "StuckDetector", "TimeoutDetector",
    # the bus, the clocks, the representation database
    "Bus", "Subscription", "Clock", "SimClock", "WallClock", "RepresentationDB",
    # missions, plug-ins, running
    "Mission", "Plan", "PlanTask", "BehaviourSpec", "Contingency", "load_mission", "Plugin", "Registry", "Runtime", "MissionResult", "run_mission",
    # errors
    "EaauvsError", "MissionError", "PluginError", "NetworkError", "BusError", "ClockError",
]


#: the module of each public name (and of ``Counter``, a benchmark message importable here), imported on first
#: use. A new public name goes in ``__all__``, here, and in the ``TYPE_CHECKING`` imports at the end (what type
#: checkers and editors read); tests/test_startup.py checks that the three agree.
_MODULES: dict[str, tuple[str, ...]] = {
    "._action": ("ActionAgent", "ActionParams", "SetpointRange"),
    "._agent": ("Agent", "AgentContext", "AgentStats", "NoParams", "Params", "Vehicle"),
    "._behaviour": ("RUNNING", "Behaviour", "BehaviourContext", "Dwell", "PredictionSpec", "Status"),
    "._bus": ("Bus", "Subscription"),
    "._clock": ("Clock", "SimClock", "WallClock"),
    "._controllers": ("PID", "PIDGains", "RateLimiter", "RateLoop"),
    "._controllers.allocation": ("ThrustAllocator", "Allocation"),
    "._detectors": ("Cusum", "Persistence", "SpikeGate", "StuckDetector", "TimeoutDetector"),
    "._environment": ("Environment", "HullSurface", "Obstacle", "PlateHull", "Sphere", "VerticalCylinder",
                     "VerticalWall"),
    "._errors": ("BusError", "ClockError", "EaauvsError", "MissionError", "NetworkError", "PluginError"),
    "._messages": ("AcquisitionContext", "Acknowledge", "ActiveBehaviours", "ActuatorCommand", "CandidateScore",
                  "Control", "Counter", "Decision", "Event", "Health", "Message", "Prediction", "ProcessReport",
                  "Representation", "SafetyLevel", "SafetyState", "ScalarSample", "Setpoint", "Severity", "Truth",
                  "Validity", "make_context", "make_prediction", "make_setpoint", "make_truth", "OperatorReply",
                  "SignedCommand", "SAFETY_LEVELS", "SEVERITY_ORDER"),
    "._mission": ("Mission", "Plan", "PlanTask", "BehaviourSpec", "Contingency", "load_mission"),
    "._perception": ("PerceptionAgent", "PerceptionParams", "acquisition_context"),
    ".physics": ("G", "P_ATM_PA", "rotation_zyx", "seawater_density"),
    "._plant": ("ActuatorSpec", "InitialState", "Plant", "PlantParams"),
    "._registry": ("Plugin", "Registry"),
    "._representations": ("RepresentationDB",),
    "._rigid_body": ("STATE_SIZE", "Contributor", "ForceContributor", "PlantState", "RigidBody", "initial_state",
                    "rk4_increment"),
    "._mission_result": ("MissionResult",),
    "._runtime": ("Runtime", "run_mission"),
    "._sensor": ("FAULT_TYPES", "ActiveFault", "NormalStream", "Sensor", "SensorParams", "build_sensors"),
    "._sensor_messages": ("SENSOR_MESSAGES", "BatterySample", "CameraFrame", "DvlSample", "EncoderSample",
                         "ImuSample", "InsSample", "InternalPressureSample", "LeakSample", "PressureSample",
                         "SonarSample", "make_battery_sample", "make_dvl_sample", "make_encoder_sample",
                         "make_imu_sample", "make_ins_sample", "make_internal_pressure_sample", "make_leak_sample",
                         "make_pressure_sample", "make_sonar_sample"),
}
_MODULE_OF = {name: module for module, names in _MODULES.items() for name in names}


def __getattr__(name: str) -> object:
    """A public name, imported from its module the first time it is asked for, then kept here."""
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'eaauvs' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(globals().keys() | _MODULE_OF.keys())


if TYPE_CHECKING:  # what type checkers and editors see: the same names, imported at once
    from ._action import ActionAgent, ActionParams, SetpointRange
    from ._agent import Agent, AgentContext, AgentStats, NoParams, Params, Vehicle
    from ._behaviour import RUNNING, Behaviour, BehaviourContext, Dwell, PredictionSpec, Status
    from ._bus import Bus, Subscription
    from ._clock import Clock, SimClock, WallClock
    from ._controllers import PID, PIDGains, RateLimiter, RateLoop
    from ._controllers.allocation import Allocation, ThrustAllocator
    from ._detectors import Cusum, Persistence, SpikeGate, StuckDetector, TimeoutDetector
    from ._environment import Environment, HullSurface, Obstacle, PlateHull, Sphere, VerticalCylinder, VerticalWall
    from ._errors import BusError, ClockError, EaauvsError, MissionError, NetworkError, PluginError
    from ._messages import (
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
        make_prediction,
        make_setpoint,
        make_truth,
        OperatorReply,
        SignedCommand,
        SAFETY_LEVELS,
        SEVERITY_ORDER,
    )
    from ._mission import BehaviourSpec, Contingency, Mission, Plan, PlanTask, load_mission
    from ._perception import PerceptionAgent, PerceptionParams, acquisition_context
    from .physics import G, P_ATM_PA, rotation_zyx, seawater_density
    from ._plant import ActuatorSpec, InitialState, Plant, PlantParams
    from ._registry import Plugin, Registry
    from ._representations import RepresentationDB
    from ._rigid_body import (
        STATE_SIZE,
        Contributor,
        ForceContributor,
        PlantState,
        RigidBody,
        initial_state,
        rk4_increment,
    )
    from ._mission_result import MissionResult
    from ._runtime import Runtime, run_mission
    from ._sensor import FAULT_TYPES, ActiveFault, NormalStream, Sensor, SensorParams, build_sensors
    from ._sensor_messages import (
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
        make_battery_sample,
        make_dvl_sample,
        make_encoder_sample,
        make_imu_sample,
        make_ins_sample,
        make_internal_pressure_sample,
        make_leak_sample,
        make_pressure_sample,
        make_sonar_sample,
    )
