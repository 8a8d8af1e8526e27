"""The mission file: one pydantic model tree, ``extra="forbid"`` throughout.

:func:`load_mission` reads the YAML safely (duplicate keys and custom tags are
errors), validates the tree, then validates each agent's and the vehicle's
``params`` against the plug-in's own Params model, so that every problem is
reported before anything starts, as ``file:line:column: field.path: what was
expected``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, field_validator, model_validator

from ._action import ActionAgent
from ._errors import MissionError
from ._registry import Registry
from ._yamlsource import MissionSourceError, SourceMap, format_validation_errors, load_yaml, render_loc

__all__ = [
    "Mission", "VehicleSpec", "FaultSpec", "EnvironmentSpec", "CurrentSpec", "DisturbanceSpec", "HullSpec", "WaterSpec", "ClockSpec", "WatchdogSpec", "AgentSpec",
    "Plan", "PlanTask", "BehaviourSpec", "Contingency", "Until", "Criterion", "RecordSpec", "NetworkSpec", "TlsSpec", "UserAuthSpec", "AccessSpec",
    "CommanderSpec", "LimitsSpec", "PreflightSpec", "PreflightAllow", "load_mission", "INTERFACE_AGENT",
    "DEFAULT_LISTEN", "SAFETY_AGENT", "DECISION_AGENT", "NodeSpec", "added_agents",
]

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"
DEFAULT_LISTEN = "tcp/127.0.0.1:0"  # a free loopback port, chosen at start (eaauvs._network.open_bound_session)
SAFETY_AGENT = "safety-envelope"  # the agent that enforces the mission's 'safety' section
DECISION_AGENT = "decision"  # the agent that executes the mission's 'plan'
INTERFACE_AGENT = "interface"  # the agent that verifies operator commands
TRUTH_FIELDS = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
M = TypeVar("M", bound=BaseModel)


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
    channel: str | None = Field(None, pattern=r"^[a-z_]+(\[[0-9]+\])?$",
                                description="bias, drift, spike or noise_burst on one field of the sample, or one "
                                "element of a vector field: e.g. angular_rate[2] (the yaw-rate gyro), attitude[2] "
                                "(the heading); none: every value field")

    @model_validator(mode="after")
    def _ordered(self) -> "FaultSpec":
        if self.end is not None and self.end <= self.start:
            raise ValueError("'end' must come after 'start'")
        if self.type in ("noise_burst", "delay") and self.magnitude < 0.0:
            what = "a standard deviation" if self.type == "noise_burst" else "a delay in s"
            raise ValueError(f"a {self.type}'s 'magnitude' is {what}, so at least 0 (got {self.magnitude:g})")
        if self.channel is not None and self.type not in ("bias", "drift", "spike", "noise_burst"):
            raise ValueError(f"a {self.type} fault acts on the whole sample; only bias, drift, spike and "
                             "noise_burst take a 'channel'")
        if self.magnitude == 0.0 and self.type in ("bias", "drift", "spike", "noise_burst"):
            raise ValueError(f"a {self.type} of magnitude 0 does nothing; give 'magnitude' in the sensor's units")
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


class _VerticalExtent(Strict):
    top: float = Field(0.0, ge=0.0, description="depth of the top edge (m); 0 reaches the surface")
    bottom: float | None = Field(None, gt=0.0, description="depth of the bottom edge (m); none: down to the "
                                                           "sea floor (or without end in deep water)")

    @model_validator(mode="after")
    def _extent(self) -> "_VerticalExtent":
        if self.bottom is not None and self.bottom <= self.top:
            raise ValueError(f"'bottom' ({self.bottom:g} m) must be deeper than 'top' ({self.top:g} m)")
        return self


class SphereObstacle(Strict):
    """A sphere (a buoy, a boulder, a mooring float): centre (NED, m) and radius (m)."""

    type: Literal["sphere"]
    center: tuple[float, float, float] = Field(description="NED, m")
    radius: PositiveFloat = Field(description="m")


class CylinderObstacle(_VerticalExtent):
    """A vertical cylinder (a pile, a mooring line's riser, a jacket leg) between the depths top and bottom."""

    type: Literal["cylinder"]
    center: tuple[float, float] = Field(description="north, east of its axis, m")
    radius: PositiveFloat = Field(description="m")


class WallObstacle(_VerticalExtent):
    """A vertical wall (a quay, a dam, a ship's side) from ``start`` to ``end`` (north, east, m), top to bottom."""

    type: Literal["wall"]
    start: tuple[float, float] = Field(description="north, east of one end, m")
    end: tuple[float, float] = Field(description="north, east of the other end, m")

    @model_validator(mode="after")
    def _length(self) -> "WallObstacle":
        if self.start == self.end:
            raise ValueError("a wall's 'start' and 'end' must differ")
        return self


Obstacle = Annotated[SphereObstacle | CylinderObstacle | WallObstacle, Field(discriminator="type")]


class EnvironmentSpec(Strict):
    seed: int = Field(0, ge=0, description="the random seed; --seed overrides it")
    water: WaterSpec = WaterSpec()
    current: CurrentSpec = CurrentSpec()
    disturbance: DisturbanceSpec = DisturbanceSpec()
    hull: HullSpec | None = None
    bottom_depth: float | None = Field(None, gt=0.0, description="sea-floor depth (m); none for deep water")
    obstacles: list[Obstacle] = Field(default_factory=list, description="fixed obstacles the sonars see: "
                                      "sphere, cylinder (vertical), wall (vertical); the camera does not draw them")


class WatchdogSpec(Strict):
    """The watchdogs of the event loop, a thread outside it (eaauvs._watchdog)."""

    stall_s: float | None = Field(0.5, ge=0.01, description="wall clock: s the event loop may go without running "
                                  "before the watchdog puts the actuators to their safe values and names the agent "
                                  "holding it; none: off")
    no_progress_s: float | None = Field(10.0, ge=0.1, description="simulated clock: s of wall time without simulated "
                                        "time advancing, the loop free, before the mission fails naming the agents "
                                        "not waiting on the clock; none: off")


class ClockSpec(Strict):
    mode: Literal["simulated", "realtime"] = "simulated"
    until: PositiveFloat = Field(60.0, description="mission end time (s)")
    fast_hz: PositiveFloat = Field(50.0, description="rate of the fast (perception-action) loop")
    slow_hz: PositiveFloat = Field(2.0, description="rate of the slow (diagnostic-decision) loop")
    end_with_plan: bool = Field(True, description="end the mission when the plan ends (completed, failed or "
                                "aborted), ``linger`` s later; otherwise run to ``until``")
    linger: float = Field(2.0, ge=0.0, description="s the mission goes on after the plan has ended")
    watchdog: WatchdogSpec = WatchdogSpec()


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
    """When a task ends. With neither field, it ends when every behaviour that can complete has completed."""

    time: PositiveFloat | None = Field(None, description="s after the task starts; reaching it ends the task "
                                       "(as a success unless 'completed' is also given: then it is a timeout)")
    completed: list[str] = Field(default_factory=list, description="behaviour names: the task ends (succeeded) "
                                 "when all of these have completed")


class BehaviourSpec(Strict):
    """One behaviour of a task: a plug-in of ``eaauvs.behaviours`` with its parameters.

    Behaviours in the same ``group`` are alternatives: the decision agent runs
    the eligible one (score at least ``min_score``) of highest ``priority``,
    the best score breaking ties. Behaviours in different groups run together;
    where two propose the same setpoint, the higher priority wins.
    """

    type: str = Field(description="a plug-in name in the eaauvs.behaviours group")
    name: str | None = Field(None, pattern=NAME_PATTERN, description="defaults to the type; unique in the task")
    group: str | None = Field(None, description="alternatives share a group; defaults to the behaviour's name")
    priority: int = Field(0, description="higher wins a conflict over a setpoint, and a choice within a group")
    min_score: float | None = Field(None, ge=0.0, description="the score below which it is not eligible; "
                                    "default: the behaviour's own, else half the sum of its weights")
    weights: dict[str, float] = Field(default_factory=dict, description="kind -> weight; overrides the "
                                      "behaviour's own weights for these kinds")
    params: dict[str, Any] = Field(default_factory=dict, description="validated by the behaviour plug-in")

    @property
    def behaviour_name(self) -> str:
        return self.name or self.type


class PlanTask(Strict):
    """A task: behaviours run together until the until-condition; what a failure leads to."""

    name: str = Field(pattern=NAME_PATTERN)
    behaviours: list[BehaviourSpec] = Field(min_length=1)
    until: Until = Until()
    on_failure: str = Field("abort", description="'abort' (the plan fails), 'next' (go on with the next task) "
                            "or the name of a contingency to run; a contingency's own task that fails always "
                            "ends the plan as failed")

    @model_validator(mode="after")
    def _names(self) -> "PlanTask":
        names = [b.behaviour_name for b in self.behaviours]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"two behaviours named {twice[0]!r} in one task; give one a 'name'")
        unknown = [n for n in self.until.completed if n not in names]
        if unknown:
            raise ValueError(f"until.completed names {unknown[0]!r}, which is not a behaviour of this task "
                             f"(expected one of: {', '.join(names)})")
        return self


class Contingency(Strict):
    """Re-planning on an event: when an event of a kind in ``events`` (and matching ``match``) arrives, run ``task``.

    ``then``: ``end`` ends the plan when the contingency's task ends (as
    ``aborted``: the plan did not do its job, whatever the contingency did),
    ``resume`` goes back to the interrupted task.
    """

    name: str = Field(pattern=NAME_PATTERN)
    events: list[str] = Field(min_length=1, description="event kinds, or prefixes of them ending with '.'")
    match: dict[str, str] = Field(default_factory=dict, description="event data fields that must match: equal "
                                  "as text, or starting with the value and '/'; for a list, any element. "
                                  "E.g. {targets: depth} matches a diagnostic event about depth representations")
    min_severity: Literal["debug", "info", "warning", "error", "critical"] = "warning"
    task: PlanTask
    then: Literal["end", "resume"] = "end"


class Plan(Strict):
    tasks: list[PlanTask] = Field(default_factory=list)
    contingencies: list[Contingency] = Field(default_factory=list)
    always_needed: list[str] = Field(default_factory=list, description="representation kinds the action agents "
                                     "and the safety envelope need whatever the behaviours: never inhibited")
    start: Literal["auto", "operator"] = Field("auto", description="auto: the plan starts with the mission; "
                                               "operator: it waits for an operator's start command")

    @model_validator(mode="after")
    def _references(self) -> "Plan":
        names = [c.name for c in self.contingencies]
        for t in self.tasks + [c.task for c in self.contingencies]:
            if t.on_failure not in ("abort", "next") and t.on_failure not in names:
                raise ValueError(f"task {t.name!r}: on_failure {t.on_failure!r} is neither 'abort', 'next' nor a "
                                 f"contingency (expected one of: abort, next{''.join(', ' + n for n in names)})")
        return self


class Criterion(Strict):
    """A success criterion: a signal stays within [min, max] over [from, to].

    The signal is a truth field (``truth: z``), a representation field
    (``rep: depth, field: depth``: the ``depth`` entry of the value of each
    valid representation of kind ``depth``), or the number of events of a
    kind (``event: danger.`` counts every event whose kind starts with
    ``danger.``; ``event: plan.completed`` that kind exactly) in the window.
    ``final: true`` checks only the signal's last sample of the mission.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)
    name: str
    truth: str | None = None
    rep: str | None = None
    field: str | None = None
    event: str | None = Field(None, min_length=1, description="an event kind, or a prefix ending with '.'")
    final: bool = Field(False, description="check only the last sample before the mission ends")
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
        if sum(x is not None for x in (self.truth, self.rep, self.event)) != 1:
            raise ValueError("a criterion names exactly one signal: 'truth', 'rep' or 'event'")
        if self.event is not None and self.final:
            raise ValueError("'final' applies to a truth or rep signal, not to an event count")
        if self.rep is not None and self.field is None:
            raise ValueError("a 'rep' criterion also names the 'field' of the value to check")
        if self.min is None and self.max is None:
            raise ValueError("a criterion gives 'min', 'max' or both")
        if self.to is not None and self.to <= self.from_:
            raise ValueError("'to' must come after 'from'")
        return self


class RecordSpec(Strict):
    path: Path
    include_wall_stats: bool = Field(
        False, description="put wall-clock costs in health messages (recordings are then not reproducible)")


class TlsSpec(Strict):
    """TLS on the Zenoh links: this process's certificate and key, and the authority it trusts.

    ``eaauvs keys init DIR`` makes every file: ``ca.pem``; ``vehicle.pem``/``vehicle.key`` for the vehicle,
    ``operator.pem``/``operator.key`` and ``viewer.pem``/``viewer.key`` for consoles.
    """

    ca: Path = Field(description="the certificate authority's certificate (PEM) that signed the peers' certificates")
    certificate: Path = Field(description="this process's certificate (PEM)")
    key: Path = Field(description="this process's private key (PEM)")
    mutual: bool = Field(True, description="every peer must present a certificate from 'ca' (mutual TLS)")


class UserAuthSpec(Strict):
    """Zenoh's user-password authentication, beside or instead of client certificates."""

    user: str | None = Field(None, description="the user this process authenticates as when it connects")
    password_file: Path | None = Field(None, description="a file holding that user's password (one line)")
    dictionary: Path | None = Field(None, description="the users a listener accepts: one 'user:password' a line")

    @model_validator(mode="after")
    def _complete(self) -> "UserAuthSpec":
        if (self.user is None) != (self.password_file is None):
            raise ValueError("give 'user' and 'password_file' together")
        if self.user is None and self.dictionary is None:
            raise ValueError("give 'user' and 'password_file', 'dictionary', or both")
        return self


class AccessSpec(Strict):
    """Zenoh access control on this process's session: who is which role, by certificate common name
    or user name. A vehicle may publish and subscribe anywhere; an operator may also put operator
    commands; a viewer may only subscribe. Anyone else is denied everything."""

    vehicle: list[str] = Field(default_factory=lambda: ["vehicle"], description="common names or users of vehicles")
    operator: list[str] = Field(default_factory=lambda: ["operator"], description="common names or users of operators")
    viewer: list[str] = Field(default_factory=lambda: ["viewer"], description="common names or users of viewers")


class CommanderSpec(Strict):
    """One signer of operator commands the vehicle accepts (end-to-end, whatever the transport)."""

    name: str = Field(pattern=NAME_PATTERN, description="the signer's name, as its commands give it")
    role: Literal["operator", "viewer"] = Field(description="operator: may send every command; viewer: none")
    public_key: Path = Field(description="its Ed25519 public key (PEM), e.g. operator.sign.pub from eaauvs keys init")


class LimitsSpec(Strict):
    """Bounds on what remote participants send."""

    payload_bytes: int = Field(64 * 1024, ge=1024, le=64 * 1024 * 1024,
                               description="bytes; a larger remote payload is dropped before decoding")
    camera_bytes: int = Field(4 * 1024 * 1024, ge=1024, le=256 * 1024 * 1024,
                              description="bytes; the limit for camera frames")
    commands_per_s: PositiveFloat = Field(50.0, description="operator commands a second per origin, sustained "
                                          "(a console teleoperating sends 25: axes at 20 Hz, heartbeats at 5 Hz)")
    command_burst: int = Field(100, ge=1, description="operator commands per origin in a burst")


class NetworkSpec(Strict):
    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(default_factory=lambda: [DEFAULT_LISTEN],
                              description="endpoints to listen on; port 0 is a free port, chosen at start and "
                              "printed (default: a free port on loopback)")
    connect: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    tls: TlsSpec | None = Field(None, description="TLS (and by default mutual TLS) on tls/ endpoints")
    auth: UserAuthSpec | None = Field(None, description="user-password authentication")
    access: AccessSpec | None = Field(None, description="access control by role; on by default with 'tls' or 'auth'")
    commanders: list[CommanderSpec] = Field(default_factory=list, description="who may sign operator commands")
    command_window_s: PositiveFloat = Field(5.0, description="s; a command sent longer ago or further ahead is refused")
    limits: LimitsSpec = LimitsSpec()
    accept_remote: list[str] = Field(default_factory=list, description="keys under the vehicle (e.g. sensor/**) that "
                                     "other processes of this mission publish; remote writes elsewhere are dropped")
    insecure: bool = Field(False, description="allow listening beyond loopback without TLS and authentication "
                           "(a warning event at start)")

    @property
    def access_control(self) -> AccessSpec | None:
        """The access rules in force: as given, or the default roles when the links are authenticated."""
        if self.access is not None:
            return self.access
        if self.tls is not None or self.auth is not None:
            return AccessSpec()
        return None


class PreflightAllow(Strict):
    """A preflight finding the mission makes on purpose: a warning instead of a refusal (eaauvs.preflight)."""

    check: str = Field(min_length=1, description="the check, as the finding's [preflight: ...] names it: max_depth, "
                       "min_altitude, region, seabed, surface, obstacle, actuator_name, actuator_range, "
                       "setpoint_name, setpoint_range")
    at: str | None = Field(None, min_length=1, description="the field, as the finding gives it (e.g. "
                           "plan.tasks[0].behaviours[0].params.depth), or a prefix of it; none: anywhere")
    reason: str = Field(min_length=1, description="why the mission means it; printed with the warning")


class PreflightSpec(Strict):
    allow: list[PreflightAllow] = Field(default_factory=list, description="findings the mission makes on purpose")


class NodeSpec(Strict):
    """One process of a distributed mission (eaauvs._nodes): the agents and the vehicle (the plant) it runs."""

    run: list[str] = Field(min_length=1, description="names of the mission's agents, and the vehicle's name for "
                           "the plant, that this node runs (an agent the runtime adds itself, as 'decision' for "
                           "the plan, 'interface' or 'safety-envelope', runs on the vehicle's node unless named)")


NodeName = Annotated[str, Field(pattern=NAME_PATTERN)]


class Mission(Strict):
    """A mission: what runs, where, for how long, and what success means."""

    name: str = Field(pattern=NAME_PATTERN)
    description: str = ""
    vehicle: VehicleSpec
    environment: EnvironmentSpec = EnvironmentSpec()
    clock: ClockSpec = ClockSpec()
    agents: list[AgentSpec] = Field(default_factory=list)
    plan: Plan = Plan()
    success: list[Criterion] = Field(default_factory=list)
    safety: dict[str, Any] | None = Field(None, description="limits of the safety envelope: the parameters of "
                                          "the 'safety-envelope' agent, which runs whenever this is given")
    record: RecordSpec | None = None
    network: NetworkSpec = NetworkSpec()
    preflight: PreflightSpec = Field(PreflightSpec(), description="checks against the safety envelope, the "
                                     "vehicle and the environment before anything runs: what the mission allows")
    nodes: dict[NodeName, NodeSpec] | None = Field(None, description="node name -> what it runs, for 'eaauvs run "
                                                   "--processes' and 'eaauvs node'; without --processes the "
                                                   "mission runs in one process as if this were absent")

    @field_validator("nodes", mode="before", json_schema_input_type=dict[NodeName, NodeSpec | list[str]] | None)
    @classmethod
    def _nodes_shorthand(cls, v: Any) -> Any:
        if isinstance(v, dict):
            return {k: {"run": n} if isinstance(n, list) else n for k, n in v.items()}
        return v

    @field_validator("plan", mode="before", json_schema_input_type=Plan | list[PlanTask])
    @classmethod
    def _plan_shorthand(cls, v: Any) -> Any:
        return {"tasks": v} if isinstance(v, list) else v

    @field_validator("record", mode="before", json_schema_input_type=RecordSpec | Path | None)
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


def load_mission(path: Path | str, registry: Registry, warnings: list[str] | None = None, *,
                 paths_from: Path | None = None) -> Mission:
    """Read, validate and check a mission file (preflight included); raise MissionError listing every problem.

    The preflight findings the mission allows are appended to ``warnings``, positioned as problems are. The
    relative paths the mission names are taken from the file's directory, or from ``paths_from``."""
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
    if mission is not None:
        mission = _beside(mission, path.parent if paths_from is None else paths_from)
        from ._network import network_problems  # network imports this module

        problems += [_at(shown, source, ("network",) + loc, text)
                     for loc, text in network_problems(mission.network, mission.clock.until)]
        if (mission.safety is not None or mission.network.commanders) and registry.get("agents", INTERFACE_AGENT) is None:
            problems.append(_at(shown, source, ("network",) if mission.network.commanders else ("safety",),
                                f"operator commands need the {INTERFACE_AGENT!r} agent to verify them, and none "
                                "is installed"))
        problems += _check_nodes(shown, mission, data, source, registry)
        from .preflight import preflight

        refused, allowed = preflight(mission, data, registry)
        problems += [_at(shown, source, loc, text) for loc, text in refused]
        if warnings is not None:
            warnings += sorted((_at(shown, source, loc, text) for loc, text in allowed), key=_line_of)
    if problems:
        problems.sort(key=lambda line: _line_of(line))
        raise MissionError(problems)
    assert mission is not None
    return mission


def _beside(model: M, base: Path) -> M:
    """``model`` with every relative path it names (``record``, the network's certificates, keys and password
    files) taken from ``base``, the mission file's directory, as an editor takes ``$schema``: a mission names the
    same files from whatever directory it is run."""
    update = {}
    for name in type(model).model_fields:
        old = getattr(model, name)
        new = _rebased(old, base)
        if new is not old:
            update[name] = new
    return model.model_copy(update=update) if update else model


def _rebased(value: Any, base: Path) -> Any:
    if isinstance(value, Path):
        return value if value.is_absolute() else base / value
    if isinstance(value, BaseModel):
        return _beside(value, base)
    if isinstance(value, list):
        new = [_rebased(v, base) for v in value]
        return new if any(a is not b for a, b in zip(new, value)) else value
    return value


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
    problems += _check_plan(shown, data.get("plan"), source, registry)
    plan = data.get("plan")
    if plan and registry.get("agents", DECISION_AGENT) is None:
        problems.append(_at(shown, source, ("plan",), f"the mission has a plan but no {DECISION_AGENT!r} agent "
                            "is installed to execute it"))
    takers = [i for i, spec in enumerate(agents if isinstance(agents, list) else [])
              if isinstance(spec, dict) and isinstance(spec.get("type"), str)
              and (plug := registry.get("agents", spec["type"])) is not None
              and plug.params_model is not None and "plan" in plug.params_model.model_fields]
    if plan and not takers and DECISION_AGENT in seen:
        problems.append(_at(shown, source, ("agents", seen[DECISION_AGENT], "name"),
                            f"the name {DECISION_AGENT!r} is the decision agent's, which the plan needs; "
                            "give this agent another name"))
    safety = data.get("safety")
    if isinstance(safety, dict):
        splug = registry.get("agents", SAFETY_AGENT)
        if splug is None:
            problems.append(_at(shown, source, ("safety",), f"the mission sets safety limits but no "
                                f"{SAFETY_AGENT!r} agent is installed to enforce them"))
        else:
            problems += _check_params(shown, source, ("safety",), splug.params_model, safety)
        if SAFETY_AGENT in seen:
            problems.append(_at(shown, source, ("safety",), f"give the limits either in 'safety' or in the "
                                f"params of agents[{seen[SAFETY_AGENT]}], not both"))
    problems += _check_envelope_reach(shown, data, source, registry)
    if isinstance(vehicle, dict) and vehicle.get("name", "auv1") in seen:
        problems.append(_at(shown, source, ("vehicle", "name"), "the vehicle's name is also an agent's name"))
    return problems


def added_agents(mission: Mission, registry: Registry) -> list[str]:
    """The agents the runtime adds to the listed ones (eaauvs._runtime): a decision agent for the plan unless a
    listed one takes it, the interface agent for operator commands, the safety envelope for 'safety'."""
    listed = {a.agent_name for a in mission.agents}
    deciders = [a for a in mission.agents if (p := registry.get("agents", a.type)) is not None
                and p.params_model is not None and "plan" in p.params_model.model_fields]
    added = []
    if (mission.plan.tasks or mission.plan.contingencies) and not deciders:
        added.append(DECISION_AGENT)
    if (mission.safety is not None or mission.network.commanders) and INTERFACE_AGENT not in listed:
        added.append(INTERFACE_AGENT)
    if mission.safety is not None:
        added.append(SAFETY_AGENT)
    return added


def _check_nodes(shown: str, mission: Mission, data: dict[str, Any], source: SourceMap,
                 registry: Registry) -> list[str]:
    """Each agent and the vehicle on exactly one node; every name a node runs one of the mission's."""
    raw = data.get("nodes")
    if mission.nodes is None or not isinstance(raw, dict):
        return []
    vehicle = mission.vehicle.name
    listed = [a.agent_name for a in mission.agents]
    added = added_agents(mission, registry)
    known = [vehicle, *listed, *added]
    problems: list[str] = []
    placed: dict[str, str] = {}
    for node, spec in mission.nodes.items():
        entry = raw.get(node)
        base = ("nodes", node) if isinstance(entry, list) else ("nodes", node, "run")
        for i, name in enumerate(spec.run):
            if name in placed:
                where = "twice on node" if placed[name] == node else f"on two nodes, {placed[name]!r} and"
                problems.append(_at(shown, source, base + (i,), f"{name!r} is {where} {node!r}; an agent or "
                                    "the vehicle runs in exactly one process"))
            elif name not in known:
                problems.append(_at(shown, source, base + (i,), f"{name!r} is neither the vehicle nor an agent of "
                                    f"this mission; expected one of: {', '.join(known)}"))
            placed.setdefault(name, node)
    nodes = ", ".join(mission.nodes)
    if vehicle not in placed:
        problems.append(_at(shown, source, ("vehicle", "name") if "name" in (data.get("vehicle") or {}) else
                            ("vehicle",), f"the vehicle {vehicle!r} is on no node; name it in the 'run' list of "
                            f"the node that runs the plant (one of: {nodes})"))
    for i, spec in enumerate(mission.agents):
        if spec.agent_name not in placed:
            problems.append(_at(shown, source, ("agents", i), f"agent {spec.agent_name!r} is on no node; name it "
                                f"in the 'run' list of one of the nodes ({nodes})"))
    return problems


def _check_envelope_reach(shown: str, data: dict[str, Any], source: SourceMap, registry: Registry) -> list[str]:
    """With a safety envelope, every agent that publishes actuator commands must obey it: an ActionAgent."""
    agents = data.get("agents")
    specs = [(i, spec) for i, spec in enumerate(agents if isinstance(agents, list) else [])
             if isinstance(spec, dict) and isinstance(spec.get("type"), str)]
    if not isinstance(data.get("safety"), dict) and not any(spec["type"] == SAFETY_AGENT for _, spec in specs):
        return []
    problems: list[str] = []
    for i, spec in specs:
        plug = registry.get("agents", spec["type"])
        if plug is None or not getattr(plug.obj, "actuates", False) or issubclass(plug.obj, ActionAgent):
            continue
        name = spec.get("name") or spec["type"]
        problems.append(_at(shown, source, ("agents", i, "type"),
                            f"agent {name!r} publishes actuator commands but is not an action agent "
                            f"(eaauvs._action.ActionAgent), so the safety envelope could not hold, surface or "
                            f"stop the vehicle through it; drive these actuators with an action agent, or remove "
                            f"the safety envelope from this mission"))
    return problems


def _check_plan(shown: str, plan: Any, source: SourceMap, registry: Registry) -> list[str]:
    """Each behaviour's type and parameters, in the tasks and the contingencies' tasks."""
    if isinstance(plan, list):
        plan, base = {"tasks": plan}, ("plan",)
        where = [(base + (i,), t) for i, t in enumerate(plan["tasks"])]
    elif isinstance(plan, dict):
        tasks, contingencies = plan.get("tasks"), plan.get("contingencies")
        where = [(("plan", "tasks", i), t) for i, t in enumerate(tasks if isinstance(tasks, list) else [])]
        for i, c in enumerate(contingencies if isinstance(contingencies, list) else []):
            if isinstance(c, dict):
                where.append((("plan", "contingencies", i, "task"), c.get("task")))
    else:
        return []
    problems: list[str] = []
    for loc, task in where:
        if not isinstance(task, dict) or not isinstance(task.get("behaviours"), list):
            continue
        for j, b in enumerate(task["behaviours"]):
            if not isinstance(b, dict) or not isinstance(b.get("type"), str):
                continue
            plug = registry.get("behaviours", b["type"])
            bloc = loc + ("behaviours", j)
            if plug is None:
                problems.append(_at(shown, source, bloc + ("type",), f"unknown behaviour type {b['type']!r}; "
                                    f"expected one of: {', '.join(registry.names('behaviours'))}"))
            elif isinstance(b.get("params", {}), dict):
                problems += _check_params(shown, source, bloc + ("params",), plug.params_model, b.get("params", {}))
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
