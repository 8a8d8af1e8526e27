"""The mission file: one pydantic model tree, ``extra="forbid"`` throughout.

:func:`load_mission` reads the YAML safely (duplicate keys and custom tags are
errors), validates the tree, then validates each agent's and the vehicle's
``params`` against the plug-in's own Params model, so that every problem is
reported before anything starts, as ``file:line:column: field.path: what was
expected``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, field_validator, model_validator

from .errors import MissionError
from .registry import Registry
from .yamlsource import MissionSourceError, SourceMap, format_validation_errors, load_yaml, render_loc

__all__ = [
    "Mission", "VehicleSpec", "FaultSpec", "EnvironmentSpec", "CurrentSpec", "DisturbanceSpec", "HullSpec", "WaterSpec", "ClockSpec", "AgentSpec",
    "PlanTask", "Until", "Criterion", "SafetySpec", "RecordSpec", "NetworkSpec", "load_mission",
    "DEFAULT_LISTEN",
]

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"
TRUTH_FIELDS = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class FaultSpec(Strict):
    """A sensor fault injected into the plant between ``start`` and ``end`` (s)."""

    sensor: str = Field(description="a sensor of the vehicle, e.g. pressure, imu, dvl, camera")
    type: Literal["stuck", "dropout", "bias", "drift", "spike", "noise_burst", "delay", "dark"]
    start: float = Field(ge=0.0, description="s")
    end: float | None = Field(None, gt=0.0, description="s; none for the rest of the mission")
    magnitude: float = Field(0.0, description="bias or spike: offset; drift: offset per s; "
                                              "noise_burst: std; delay: s; all in the sensor's units")

    @model_validator(mode="after")
    def _ordered(self) -> "FaultSpec":
        if self.end is not None and self.end <= self.start:
            raise ValueError("'end' must come after 'start'")
        return self


class VehicleSpec(Strict):
    """Which plant (or hardware driver) to run, and its parameters."""

    type: str = Field(description="a plug-in name in the eaauvs.vehicles group")
    name: str = Field("auv1", pattern=NAME_PATTERN, description="the vehicle's name in the key space")
    rate_hz: PositiveFloat | None = Field(None, description="plant step rate; the plug-in's default if absent")
    params: dict[str, Any] = Field(default_factory=dict, description="validated by the vehicle plug-in")
    faults: list[FaultSpec] = Field(default_factory=list, description="sensor faults to inject")


class CurrentSpec(Strict):
    """A current in NED: speed (m/s) and the direction it flows towards (deg from north).

    The speed varies as ``speed + variation_amplitude * sin(2 pi t / variation_period)``.
    """

    speed: float = Field(0.0, ge=0.0, le=10.0)
    direction_deg: float = Field(0.0, ge=-360.0, le=360.0)
    variation_amplitude: float = Field(0.0, ge=0.0, le=5.0, description="m/s")
    variation_period: PositiveFloat = Field(600.0, description="s")


class DisturbanceSpec(Strict):
    """The Searazor paper's disturbance force: a low-frequency sinusoid plus Gaussian noise (N)."""

    amplitude: float = Field(0.0, ge=0.0, description="N")
    frequency_hz: PositiveFloat = Field(0.1, description="Hz, the wave")
    noise_std: float = Field(0.0, ge=0.0, description="N, the random current")
    noise_hz: PositiveFloat = Field(10.0, description="Hz, how often the noise is drawn (held between)")


class HullSpec(Strict):
    """The hull surface: a flat plate for now. 0 deg is a floor, 90 deg a vertical wall."""

    inclination_deg: float = Field(90.0, ge=0.0, le=180.0)
    origin: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="a point of the plate, NED, m")


class WaterSpec(Strict):
    salinity_psu: float = Field(35.0, ge=0.0, le=45.0)
    temperature_c: float = Field(10.0, ge=-2.5, le=40.0)


class EnvironmentSpec(Strict):
    seed: int = Field(0, ge=0, description="the random seed; --seed overrides it")
    water: WaterSpec = WaterSpec()
    current: CurrentSpec = CurrentSpec()
    disturbance: DisturbanceSpec = DisturbanceSpec()
    hull: HullSpec | None = None
    bottom_depth: float | None = Field(None, gt=0.0, description="sea-floor depth (m); none for deep water")


class ClockSpec(Strict):
    mode: Literal["simulated", "realtime"] = "simulated"
    until: PositiveFloat = Field(60.0, description="mission end time (s)")
    fast_hz: PositiveFloat = Field(50.0, description="rate of the fast (perception-action) loop")
    slow_hz: PositiveFloat = Field(2.0, description="rate of the slow (diagnostic-decision) loop")


class AgentSpec(Strict):
    type: str = Field(description="a plug-in name in the eaauvs.agents group")
    name: str | None = Field(None, pattern=NAME_PATTERN, description="defaults to the type")
    loop: Literal["fast", "slow", "event"] | None = Field(None, description="overrides the agent's declared loop")
    rate_hz: PositiveFloat | None = Field(None, description="its own rate; overrides loop")
    overrun: Literal["skip", "catch_up"] | None = None
    on_crash: Literal["restart", "fail", "ignore"] = "restart"
    max_restarts: int = Field(5, ge=0, description="past this many restarts the crash fails the mission")
    params: dict[str, Any] = Field(default_factory=dict, description="validated by the agent plug-in")

    @property
    def agent_name(self) -> str:
        return self.name or self.type


class Until(Strict):
    time: PositiveFloat | None = Field(None, description="seconds after the task starts")


class PlanTask(Strict):
    behaviour: str
    params: dict[str, Any] = Field(default_factory=dict)
    until: Until | None = None


class Criterion(Strict):
    """A success criterion: a signal stays within [min, max] over [from, to].

    The signal is a truth field (``truth: z``) or a representation field
    (``rep: depth, field: depth``: the ``depth`` entry of the value of each
    valid representation of kind ``depth``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)
    name: str
    truth: str | None = None
    rep: str | None = None
    field: str | None = None
    min: float | None = None
    max: float | None = None
    from_: float = Field(0.0, alias="from", ge=0.0)
    to: float | None = Field(None, gt=0.0)

    @field_validator("truth")
    @classmethod
    def _truth_field(cls, v: str | None) -> str | None:
        if v is not None and v not in TRUTH_FIELDS and not v.startswith("state."):
            raise ValueError(f"expected one of {', '.join(TRUTH_FIELDS)} or state.<name>")
        return v

    @model_validator(mode="after")
    def _one_signal(self) -> "Criterion":
        if (self.truth is None) == (self.rep is None):
            raise ValueError("a criterion names exactly one signal: 'truth' or 'rep'")
        if self.rep is not None and self.field is None:
            raise ValueError("a 'rep' criterion also names the 'field' of the value to check")
        if self.min is None and self.max is None:
            raise ValueError("a criterion gives 'min', 'max' or both")
        if self.to is not None and self.to <= self.from_:
            raise ValueError("'to' must come after 'from'")
        return self


class SafetySpec(Strict):
    max_depth: PositiveFloat | None = None
    min_altitude: PositiveFloat | None = None
    operator_link_timeout: PositiveFloat | None = None


class RecordSpec(Strict):
    path: Path
    include_wall_stats: bool = Field(
        False, description="put wall-clock costs in health messages (recordings are then not reproducible)")


class NetworkSpec(Strict):
    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(default_factory=lambda: [DEFAULT_LISTEN])
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False


class Mission(Strict):
    """A mission: what runs, where, for how long, and what success means."""

    name: str = Field(pattern=NAME_PATTERN)
    description: str = ""
    vehicle: VehicleSpec
    environment: EnvironmentSpec = EnvironmentSpec()
    clock: ClockSpec = ClockSpec()
    agents: list[AgentSpec] = Field(default_factory=list)
    plan: list[PlanTask] = Field(default_factory=list)
    success: list[Criterion] = Field(default_factory=list)
    safety: SafetySpec = SafetySpec()
    record: RecordSpec | None = None
    network: NetworkSpec = NetworkSpec()

    @field_validator("record", mode="before")
    @classmethod
    def _record_shorthand(cls, v: Any) -> Any:
        return {"path": v} if isinstance(v, str) else v


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside an annotation such as ``X | None`` or ``list[X]``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _allowed_fields(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """The field names a mapping at ``loc`` accepts, for 'unknown field' messages."""
    current: type[BaseModel] | None = model
    for part in loc:
        if isinstance(part, int):
            continue
        f = current.model_fields.get(part) if current is not None else None
        current = _model_in(f.annotation) if f is not None else None
        if current is None:
            return None
    return [f.alias or n for n, f in current.model_fields.items()] if current is not None else None


def load_mission(path: Path | str, registry: Registry) -> Mission:
    """Read, validate and check a mission file; raise MissionError listing every problem."""
    path = Path(path)
    shown = str(path)
    try:
        data, source = load_yaml(path)
    except MissionSourceError as exc:
        raise MissionError([str(exc)]) from None
    if not isinstance(data, dict):
        raise MissionError([f"{shown}:1:1: the mission file must be a mapping of sections (name, vehicle, agents, ...)"])
    problems: list[str] = []
    mission: Mission | None = None
    try:
        mission = Mission.model_validate(data)
    except ValidationError as exc:
        problems += format_validation_errors(shown, exc, source, allowed=lambda loc: _allowed_fields(Mission, loc))
    # Plug-in checks read the raw tree, so that they report even when the rest is broken.
    problems += _check_plugins(shown, data, source, registry)
    if problems:
        problems.sort(key=lambda line: _line_of(line))
        raise MissionError(problems)
    assert mission is not None
    return mission


def _line_of(problem: str) -> tuple[int, int]:
    parts = problem.split(":", 3)
    try:
        return int(parts[1]), int(parts[2])
    except (IndexError, ValueError):
        return (0, 0)


def _at(shown: str, source: SourceMap, loc: tuple[Any, ...], text: str) -> str:
    line, col = source.position(loc)
    return f"{shown}:{line}:{col}: {render_loc(loc)}: {text}"


def _check_plugins(shown: str, data: dict[str, Any], source: SourceMap, registry: Registry) -> list[str]:
    problems: list[str] = []
    vehicle = data.get("vehicle")
    if isinstance(vehicle, dict) and isinstance(vehicle.get("type"), str):
        vplug = registry.get("vehicles", vehicle["type"])
        if vplug is None:
            problems.append(_at(shown, source, ("vehicle", "type"),
                                f"unknown vehicle type {vehicle['type']!r}; expected one of: "
                                f"{', '.join(registry.names('vehicles'))}"))
        elif isinstance(vehicle.get("params", {}), dict):
            params = vehicle.get("params", {})
            problems += _check_params(shown, source, ("vehicle", "params"), vplug.params_model, params)
            check = getattr(vplug.obj, "check_mission", None)
            faults = vehicle.get("faults", [])
            if check is not None and isinstance(faults, list):
                problems += [_at(shown, source, loc, text) for loc, text in check(params, faults)]
    agents = data.get("agents")
    seen: dict[str, int] = {}
    for i, spec in enumerate(agents if isinstance(agents, list) else []):
        if not isinstance(spec, dict) or not isinstance(spec.get("type"), str):
            continue
        plug = registry.get("agents", spec["type"])
        if plug is None:
            problems.append(_at(shown, source, ("agents", i, "type"),
                                f"unknown agent type {spec['type']!r}; expected one of: "
                                f"{', '.join(registry.names('agents'))}"))
        elif isinstance(spec.get("params", {}), dict):
            problems += _check_params(shown, source, ("agents", i, "params"), plug.params_model,
                                      spec.get("params", {}))
        name = spec.get("name") or spec["type"]
        if name in seen:
            problems.append(_at(shown, source, ("agents", i, "name" if spec.get("name") else "type"),
                                f"a second agent named {name!r} (the first is agents[{seen[name]}]); give it a 'name'"))
        seen.setdefault(name, i)
    if isinstance(vehicle, dict) and vehicle.get("name", "auv1") in seen:
        problems.append(_at(shown, source, ("vehicle", "name"), "the vehicle's name is also an agent's name"))
    return problems


def _check_params(shown: str, source: SourceMap, loc: tuple[Any, ...], model: type[BaseModel] | None,
                  params: dict[str, Any]) -> list[str]:
    if model is None:
        return []
    try:
        model.model_validate(params)
    except ValidationError as exc:
        return format_validation_errors(shown, exc, source, loc_prefix=loc,
                                        allowed=lambda l: _allowed_fields(model, l[len(loc):]))
    return []
