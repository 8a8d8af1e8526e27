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

from typing import Any, Callable, ClassVar, Literal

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


def validate_as(model: type[Message]) -> Callable[[dict[str, Any]], Any]:
    """``model.model_validate`` without its Python wrapper: the model's own pydantic validator, which
    ``model_validate`` (and the model's constructor) calls, so the same checks, conversions, errors and
    instance, for half the cost of a small message's ``model_validate``. The builders below use it."""
    return model.__pydantic_validator__.validate_python


_validate_acquisition_context = validate_as(AcquisitionContext)


def make_context(stamp: float, position: tuple[float, float, float] | None = None, depth: float | None = None,
                 attitude: tuple[float, float, float] | None = None,
                 altitude: float | None = None) -> AcquisitionContext:
    """``AcquisitionContext(...)`` with its fields in order, validated by pydantic."""
    return _validate_acquisition_context({"stamp": stamp, "position": position, "depth": depth, "attitude": attitude,
                                          "altitude": altitude})


_validate_representation = validate_as(Representation)


def make_representation(kind: str, source: str, stamp: float, seq: int, value: dict[str, Any], confidence: float,
                        context: AcquisitionContext, valid: bool = True, reason: str = "") -> Representation:
    """``Representation(...)`` with its fields in order, validated by pydantic (``value`` is copied)."""
    return _validate_representation({"kind": kind, "source": source, "stamp": stamp, "seq": seq, "value": value,
                                     "confidence": confidence, "context": context, "valid": valid, "reason": reason})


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


_validate_actuator_command = validate_as(ActuatorCommand)


def make_command(t: float, value: float, source: str = "", unit: str = "") -> ActuatorCommand:
    """``ActuatorCommand(...)``, validated by pydantic (a NaN is refused, as on the wire)."""
    return _validate_actuator_command({"t": t, "value": value, "unit": unit, "source": source})


class ScalarSample(Message):
    """A single-valued sensor sample (``sensor/<name>``), in ``unit``."""

    t: float
    value: float
    unit: str = ""  # a non-finite value is refused by Message's allow_inf_nan=False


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


_validate_truth = validate_as(Truth)


def make_truth(t: float, eta: tuple[float, ...], nu: tuple[float, ...], state: dict[str, float]) -> Truth:
    """``Truth(...)``, validated by pydantic (``state`` is copied)."""
    return _validate_truth({"t": t, "eta": eta, "nu": nu, "state": state})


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


_validate_prediction = validate_as(Prediction)


def make_prediction(t: float, behaviour: str, kind: str, field: str, value: float, t_for: float,
                    tolerance: float) -> Prediction:
    """``Prediction(...)``, validated by pydantic."""
    return _validate_prediction({"t": t, "behaviour": behaviour, "kind": kind, "field": field, "value": value,
                                 "t_for": t_for, "tolerance": tolerance})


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


_validate_setpoint = validate_as(Setpoint)


def make_setpoint(t: float, variable: str, value: float, source: str = "", behaviour: str = "") -> Setpoint:
    """``Setpoint(...)``, validated by pydantic (any float value: the action agent refuses a non-finite one)."""
    return _validate_setpoint({"t": t, "variable": variable, "value": value, "source": source, "behaviour": behaviour})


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
