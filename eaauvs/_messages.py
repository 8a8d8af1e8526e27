"""The typed messages of the bus.

Every message is a frozen pydantic model with ``extra="forbid"``. Its wire
form is JSON; the Zenoh encoding is ``application/json`` with the schema
``eaauvs/<Name>@<version>`` so that a client in any language knows what it
holds, and recordings carry the model's JSON Schema per channel.

Times ``t`` and ``stamp`` are seconds since mission start on the clock in use
(simulated or wall). Units are SI; angles in radians unless a name says
otherwise.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, JsonValue, field_validator

__all__ = [
    "Message",
    "Event",
    "Severity",
    "SEVERITY_ORDER",
    "AcquisitionContext",
    "Representation",
    "make_representation",
    "make_context",
    "Validity",
    "Health",
    "ActuatorCommand",
    "make_command",
    "ScalarSample",
    "Truth",
    "make_truth",
    "Counter",
    "Control",
    "ProcessReport",
    "Prediction",
    "make_prediction",
    "ActiveBehaviours",
    "Setpoint",
    "make_setpoint",
    "SafetyLevel",
    "SAFETY_LEVELS",
    "SafetyState",
    "Acknowledge",
    "SignedCommand",
    "OperatorReply",
    "CandidateScore",
    "Decision",
]

Severity = Literal["debug", "info", "warning", "error", "critical"]
SEVERITY_ORDER: dict[str, int] = {"debug": 0, "info": 1, "warning": 2, "error": 3, "critical": 4}


class Message(BaseModel):
    """Base of all bus messages: frozen, strict about unknown fields, versioned."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    schema_version: ClassVar[int] = 1

    @classmethod
    def schema_id(cls) -> str:
        return f"eaauvs/{cls.__name__}@{cls.schema_version}"


class Event(Message):
    """Something an agent, the bus or the runtime wants everyone to know.

    ``kind`` is dotted, most general first (``sensor.stuck``, ``agent.crashed``,
    ``bus.malformed_payload``); ``text`` is a sentence for a person. An event is
    published on ``event/<the first part of kind>`` (``event/bus`` for the bus's).
    """

    t: float
    kind: str = Field(min_length=1)
    severity: Severity = "info"
    source: str
    text: str
    data: dict[str, JsonValue] = Field(default_factory=dict)


class AcquisitionContext(Message):
    """Where and how the vehicle was when a representation was acquired.

    ``position`` is NED (m), ``attitude`` is (phi, theta, psi) in rad, ZYX.
    """

    stamp: float
    position: tuple[float, float, float] | None = None
    depth: float | None = None
    attitude: tuple[float, float, float] | None = None
    altitude: float | None = None


class Representation(Message):
    """One instance of a perception model, with its confidence in [0, 1].

    ``valid`` and ``reason`` are the producer's own verdict; the database also
    applies invalidations (``Validity``) from the diagnostic agent.
    """

    kind: str = Field(min_length=1)
    source: str = Field(min_length=1)
    stamp: float
    seq: int = Field(ge=0)
    value: dict[str, JsonValue]
    confidence: float = Field(ge=0.0, le=1.0)
    context: AcquisitionContext
    valid: bool = True
    reason: str = ""


# BaseModel's four slots, set through their descriptors (half the cost of object.__setattr__ by name)
_SET_DICT = BaseModel.__dict__["__dict__"].__set__
_SET_FIELDS_SET = BaseModel.__dict__["__pydantic_fields_set__"].__set__
_SET_EXTRA = BaseModel.__dict__["__pydantic_extra__"].__set__
_SET_PRIVATE = BaseModel.__dict__["__pydantic_private__"].__set__


def _checked(cls: type[Message], fields: dict[str, Any], names: frozenset[str], _new: Any = object.__new__) -> Any:
    """An instance of ``cls`` holding ``fields`` (every field, already checked by the caller), without
    pydantic's validation pass: what pydantic's own constructor leaves in the instance."""
    msg = _new(cls)
    _SET_DICT(msg, fields)
    _SET_FIELDS_SET(msg, set(names))
    _SET_EXTRA(msg, None)
    _SET_PRIVATE(msg, None)
    return msg


def _finite3(v: object) -> bool:
    """None, or a tuple of three finite floats (what a Vec3 | None field keeps as it is)."""
    if v is None:
        return True
    if type(v) is not tuple or len(v) != 3:  # type: ignore[arg-type]
        return False
    a, b, c = v  # type: ignore[misc]
    return type(a) is float and type(b) is float and type(c) is float and a - a == 0.0 and b - b == 0.0 \
        and c - c == 0.0


_CONTEXT_FIELDS = frozenset(("stamp", "position", "depth", "attitude", "altitude"))


def make_context(stamp: float, position: tuple[float, float, float] | None = None, depth: float | None = None,
                 attitude: tuple[float, float, float] | None = None,
                 altitude: float | None = None) -> AcquisitionContext:
    """``AcquisitionContext(...)``, the plain case (finite floats, 3-tuples of them or None) built without
    pydantic's pass, as :func:`make_representation` does; anything else through pydantic."""
    if (type(stamp) is float and stamp - stamp == 0.0
            and (depth is None or (type(depth) is float and depth - depth == 0.0))
            and (altitude is None or (type(altitude) is float and altitude - altitude == 0.0))
            and _finite3(position) and _finite3(attitude)):
        return _checked(AcquisitionContext, {"stamp": stamp, "position": position, "depth": depth,
                                             "attitude": attitude, "altitude": altitude}, _CONTEXT_FIELDS)
    return AcquisitionContext(stamp=stamp, position=position, depth=depth, attitude=attitude, altitude=altitude)


_REPRESENTATION_FIELDS = frozenset(("kind", "source", "stamp", "seq", "value", "confidence", "context", "valid",
                                    "reason"))


def make_representation(kind: str, source: str, stamp: float, seq: int, value: dict[str, Any], confidence: float,
                        context: AcquisitionContext, valid: bool = True, reason: str = "") -> Representation:
    """``Representation(...)``, with the same checks for the common case done here, faster than pydantic.

    When every argument is of the plain type its field declares (a finite float stamp and confidence in
    [0, 1], a non-negative int seq, non-empty str kind and source, an AcquisitionContext, a dict of str to
    finite floats, ints, strs, bools or None) the model is built from a copy of them without pydantic's
    validation pass, which would accept and keep them exactly as they are. Anything else (a NaN, a numpy
    float, a nested value, an out-of-range confidence) goes through pydantic, which converts it or raises
    its usual ValidationError. ``tests/test_messages.py`` holds both paths to the same results.
    """
    plain = (type(kind) is str and kind and type(source) is str and source and type(stamp) is float
             and stamp - stamp == 0.0 and type(seq) is int and seq >= 0 and type(confidence) is float
             and 0.0 <= confidence <= 1.0 and type(context) is AcquisitionContext and type(valid) is bool
             and type(reason) is str and type(value) is dict)
    if plain:
        for k, v in value.items():  # x - x == 0 exactly when x is finite
            t = type(v)
            if type(k) is not str or not ((t is float and v - v == 0.0) or t is int or t is str or t is bool
                                          or v is None):
                plain = False
                break
    if plain:
        return _checked(Representation, {"kind": kind, "source": source, "stamp": stamp, "seq": seq,
                                         "value": dict(value), "confidence": confidence, "context": context,
                                         "valid": valid, "reason": reason}, _REPRESENTATION_FIELDS)
    return Representation(kind=kind, source=source, stamp=stamp, seq=seq, value=value, confidence=confidence,
                          context=context, valid=valid, reason=reason)


class Validity(Message):
    """Invalidate (``valid=False``) or restore representations by kind, source, or both.

    ``None`` matches any kind or source; at least one of them is given.
    """

    t: float
    kind: str | None = None
    source: str | None = None
    valid: bool
    reason: str
    by: str

    @field_validator("source")
    @classmethod
    def _one_given(cls, v: str | None, info: Any) -> str | None:
        if v is None and info.data.get("kind") is None:
            raise ValueError("a validity change names a kind, a source, or both")
        return v


class Health(Message):
    """An agent's health, published by the supervisor once a second, and at once when it stalls.

    ``state`` is ``stalled`` while the watchdog finds the agent holding the event
    loop, or in one step for longer than its bound (:mod:`eaauvs._watchdog`).

    Wall-clock costs (``step_wall_mean_s``) are present only on the wall clock
    or when the mission asks for them, so simulated recordings stay
    reproducible byte for byte.
    """

    t: float
    agent: str
    type: str
    state: Literal["starting", "running", "stalled", "restarting", "crashed", "stopped", "failed"]
    steps: int
    restarts: int
    deadline_misses: int
    last_step_t: float | None
    error: str = ""
    step_wall_mean_s: float | None = None
    stalls: int = 0  # times the watchdog found it holding the loop, or in one step beyond its bound


class ActuatorCommand(Message):
    """A setpoint for one actuator (``actuator/<name>``), in ``unit``."""

    t: float
    value: float
    unit: str = ""
    source: str = ""


_COMMAND_FIELDS = frozenset(("t", "value", "unit", "source"))


def make_command(t: float, value: float, source: str = "", unit: str = "") -> ActuatorCommand:
    """``ActuatorCommand(...)``: finite floats and strs built without pydantic's pass, anything else through it
    (a NaN is refused there, as on the wire)."""
    if (type(t) is float and t - t == 0.0 and type(value) is float and value - value == 0.0
            and type(source) is str and type(unit) is str):
        return _checked(ActuatorCommand, {"t": t, "value": value, "unit": unit, "source": source}, _COMMAND_FIELDS)
    return ActuatorCommand(t=t, value=value, unit=unit, source=source)


class ScalarSample(Message):
    """A single-valued sensor sample (``sensor/<name>``), in ``unit``."""

    t: float
    value: float
    unit: str = ""

    @field_validator("value")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("a sensor sample must be finite")
        return v


class Truth(Message):
    """Simulation ground truth (evaluation only): eta in NED, nu in body frame.

    eta = (x, y, z, phi, theta, psi) [m, m, m, rad, rad, rad];
    nu = (u, v, w, p, q, r) [m/s, m/s, m/s, rad/s, rad/s, rad/s];
    ``state`` holds vehicle-specific quantities, named with their units.
    """

    t: float
    eta: tuple[float, float, float, float, float, float]
    nu: tuple[float, float, float, float, float, float]
    state: dict[str, float] = Field(default_factory=dict)


_TRUTH_FIELDS = frozenset(("t", "eta", "nu", "state"))


def _finite_floats(values: tuple[Any, ...], n: int) -> bool:
    if type(values) is not tuple or len(values) != n:
        return False
    for v in values:
        if type(v) is not float or v - v != 0.0:
            return False
    return True


def make_truth(t: float, eta: tuple[float, ...], nu: tuple[float, ...], state: dict[str, float]) -> Truth:
    """``Truth(...)``: 6-tuples of finite floats and a dict of str to finite floats built without pydantic's
    pass (the dict copied), anything else through it."""
    plain = type(t) is float and t - t == 0.0 and _finite_floats(eta, 6) and _finite_floats(nu, 6) \
        and type(state) is dict
    if plain:
        for k, v in state.items():
            if type(k) is not str or type(v) is not float or v - v != 0.0:
                plain = False
                break
    if plain:
        return _checked(Truth, {"t": t, "eta": eta, "nu": nu, "state": dict(state)}, _TRUTH_FIELDS)
    return Truth(t=t, eta=eta, nu=nu, state=state)  # type: ignore[arg-type]


class Counter(Message):
    """A sequence number and its time: for benchmarks and liveness checks."""

    t: float
    n: int


class Control(Message):
    """Activate or inhibit a process (``control/<agent>``), e.g. from the diagnostic agent."""

    t: float
    agent: str
    action: Literal["activate", "inhibit"]
    reason: str = ""
    by: str = ""


class ProcessReport(Message):
    """What a perception process did in the last report period (``process/<agent>``), once a second.

    ``cost_s`` is the process's declared cost per sample (s of one core), so
    decisions on it are reproducible; ``wall_mean_s``/``wall_max_s`` are the
    measured processing times, present only on the wall clock or when the
    mission asks for wall statistics (they would make recordings differ).
    """

    t: float
    agent: str
    kinds: list[str]
    active: bool
    processed: int
    discarded: int
    cost_s: float = Field(ge=0.0)
    load: float = Field(ge=0.0, description="declared cost x samples per second: fraction of one core")
    wall_mean_s: float | None = None
    wall_max_s: float | None = None


class Prediction(Message):
    """A behaviour's prediction of its next perception (``behaviour/prediction/<behaviour>``).

    The behaviour predicts ``field`` of the representation ``kind`` at time
    ``t_for`` from the previous perception and its current command; the
    diagnostic agent compares it with what is then perceived ("internal
    coupling") and reports whether the behaviour runs normally.
    """

    t: float
    behaviour: str
    kind: str
    field: str
    value: float
    t_for: float
    tolerance: float = Field(gt=0.0, description="the residual, in the field's unit, that counts as abnormal")


_PREDICTION_FIELDS = frozenset(("t", "behaviour", "kind", "field", "value", "t_for", "tolerance"))


def make_prediction(t: float, behaviour: str, kind: str, field: str, value: float, t_for: float,
                    tolerance: float) -> Prediction:
    """``Prediction(...)``: finite floats (a positive tolerance) and strs built without pydantic's pass,
    anything else through it."""
    if (type(t) is float and t - t == 0.0 and type(value) is float and value - value == 0.0
            and type(t_for) is float and t_for - t_for == 0.0 and type(tolerance) is float
            and 0.0 < tolerance < math.inf and type(behaviour) is str and type(kind) is str
            and type(field) is str):
        return _checked(Prediction, {"t": t, "behaviour": behaviour, "kind": kind, "field": field, "value": value,
                                     "t_for": t_for, "tolerance": tolerance}, _PREDICTION_FIELDS)
    return Prediction(t=t, behaviour=behaviour, kind=kind, field=field, value=value, t_for=t_for,
                      tolerance=tolerance)


class ActiveBehaviours(Message):
    """The decision agent's active behaviours and the representation kinds they need (``behaviour/active``)."""

    t: float
    behaviours: list[str]
    needs: list[str]


class Setpoint(Message):
    """A reference for the low-level controllers (``setpoint/<variable>``), SI units.

    Variables: ``depth`` (m), ``heading`` (rad, from north), ``speed`` (m/s,
    surge through the water), ``pitch`` (rad), ``north``/``east`` (m, NED
    position), ``theta_surface`` (rad, the Searazor's chassis-to-hull angle),
    ``hull_speed`` (m/s along the hull), ``turn_rate`` (rad/s, positive to
    starboard), ``wheel_left_speed``/``wheel_right_speed`` (rad/s).

    ``value`` may carry NaN or an infinity on the wire (JSON ``NaN``,
    ``Infinity``) so that the action agent, not the transport, is the one
    that refuses it, holds the last valid setpoint and says so.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=True, ser_json_inf_nan="constants")
    t: float
    variable: str = Field(min_length=1)
    value: float
    source: str = ""
    behaviour: str = ""


_SETPOINT_FIELDS = frozenset(("t", "variable", "value", "source", "behaviour"))


def make_setpoint(t: float, variable: str, value: float, source: str = "", behaviour: str = "") -> Setpoint:
    """``Setpoint(...)``: a finite time, any float value (the action agent refuses a non-finite one), a
    non-empty variable and strs built without pydantic's pass; anything else through it."""
    if (type(t) is float and t - t == 0.0 and type(value) is float and type(variable) is str and variable
            and type(source) is str and type(behaviour) is str):
        return _checked(Setpoint, {"t": t, "variable": variable, "value": value, "source": source,
                                   "behaviour": behaviour}, _SETPOINT_FIELDS)
    return Setpoint(t=t, variable=variable, value=value, source=source, behaviour=behaviour)


SafetyLevel = Literal["nominal", "warn", "hold", "surface", "all_stop"]
SAFETY_LEVELS: tuple[SafetyLevel, ...] = ("nominal", "warn", "hold", "surface", "all_stop")


class SafetyState(Message):
    """The safety envelope's state (``safety/state``), published on every slow tick and on change.

    ``level`` is the most severe of the active and latched responses.
    ``override`` holds the setpoints the envelope imposes at ``hold`` and
    ``surface`` (the action agents prefer them to the decision agent's);
    at ``all_stop`` the action agents command their safe state.
    ``latched`` lists the limits whose response holds until acknowledged.
    """

    t: float
    level: SafetyLevel
    reasons: list[str] = Field(default_factory=list)
    latched: list[str] = Field(default_factory=list)
    override: dict[str, float] = Field(default_factory=dict)


class Acknowledge(Message):
    """An operator's acknowledgement (``operator/ack``) of latched safety responses.

    ``limits`` empty acknowledges every latched limit whose condition has cleared.
    """

    t: float
    by: str = Field(min_length=1)
    limits: list[str] = Field(default_factory=list)
    text: str = ""


class SignedCommand(Message):
    """An operator command as it travels (``operator/<command>``): the command's JSON, signed end to end.

    Transport security ends at each Zenoh hop; this does not. ``signature`` is the base64 Ed25519
    signature of :func:`eaauvs.commands.signed_bytes` over every other field, so the vehicle, the
    command, the signer, the sequence number and the time are all covered: a command cannot be
    redirected to another vehicle or command, replayed, or dated anew without the signer's key.
    ``sent_ns`` is the sender's UNIX time in ns (a wall clock, whatever clock the mission runs on);
    ``seq`` increases strictly per signer.
    """

    vehicle: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
    command: str = Field(pattern=r"^[a-z][a-z0-9_-]*$", max_length=64)
    signer: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=64)
    seq: int = Field(ge=0)
    sent_ns: int = Field(ge=0)
    body: str = Field(max_length=16384, description="the command model's JSON")
    signature: str = Field(min_length=86, max_length=88, description="base64 Ed25519 signature (64 bytes)")


class OperatorReply(Message):
    """The vehicle's answer to one operator command (``operator/reply``): accepted, or refused and why."""

    t: float
    command: str
    signer: str
    seq: int
    accepted: bool
    reason: str = ""


class CandidateScore(Message):
    """One candidate behaviour's score: sum over kinds of weight x confidence x validity."""

    behaviour: str
    type: str
    score: float
    terms: dict[str, float] = Field(default_factory=dict, description="kind -> weight x confidence x validity")
    eligible: bool
    reason: str = ""


class Decision(Message):
    """What the decision agent chose and why (``behaviour/decision``), on every change."""

    t: float
    task: str
    task_index: int
    active: list[str]
    inhibited: list[str] = Field(default_factory=list)
    scores: list[CandidateScore] = Field(default_factory=list)
    reason: str
