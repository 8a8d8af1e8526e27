"""The safety envelope: graded, latched responses to operating limits, independent of the decision agent.

The envelope (``safety-envelope``, slow loop) watches a few operating limits
and publishes :class:`~eaauvs.messages.SafetyState` on ``safety/state`` at
every tick, and at once on every change. Action agents obey it
(:mod:`eaauvs.action`): at ``hold`` and ``surface`` they track its
``override`` setpoints instead of anyone else's, at ``all_stop`` they command
their safe state. It needs nothing from the decision agent, so a crashed or
confused decision agent cannot keep the vehicle from surfacing.

**Limits** (each optional; a mission's ``safety:`` section holds them):

============== ===================================================== ===================== =================
limit          measured from                                          stages (default)      response
============== ===================================================== ===================== =================
max_depth      best valid ``depth`` rep (value.depth); if none is     warn 90 %, limit,     warn, hold,
               valid, the ``navigation`` estimate (value.z)           limit + 1 m           surface
depth_estimate (with max_depth) no valid depth estimate for 3 s        lost                  surface
region         ``navigation`` x, y: a north/east box, or a circle     5 m inside, boundary, warn, hold,
                                                                      10 m outside          surface
min_altitude   best valid ``altitude`` rep                            1.5 x limit, limit    warn, surface
mission_time   the mission clock                                      90 %, limit           warn, surface
leak           ``sensor/leak`` (detected) and ``danger.leak`` events   wet                   surface
battery        ``sensor/battery`` (soc) and ``danger.low_battery``     0.3, 0.2, 0.1         warn, surface,
                                                                                            surface
adhesion       ``danger.adhesion`` events; optionally the hull         off the hull          all_stop
               ``range`` rep beyond ``max_hull_range_m``
============== ===================================================== ===================== =================

``hold`` that does not bring a limit back within ``escalate_after_s``
(max_depth and region: 30 s) becomes the limit's severe response
(``surface``). The stages and responses are parameters of each limit.

**Persistence.** A stage responds only after its condition has held
continuously for ``persist_s`` (a glitch does nothing). Conditions are
evaluated at every tick *and* in callbacks on the samples and
representations they come from, so a response comes at the sample that
completes the window, not at the next slow tick. Events from the diagnostic
agent (``danger.*``) are already debounced there and act at once.

**Hysteresis.** Once a stage is in force its condition counts as present
until the value is back inside a clear threshold (``hysteresis_*`` inside
the trigger threshold), and, for the leak, until ``clear_s`` have passed
without it: a value hovering at a threshold does not flap.

**Latching and acknowledgement.** ``warn`` is not latched: it clears by
itself with hysteresis. ``hold``, ``surface`` and ``all_stop`` are latched,
as ArduSub's failsafes and DUNE's supervisors latch: the level stays until
the condition has cleared *and* an :class:`~eaauvs.messages.Acknowledge` on
``command/ack`` names the limit (``limits: []`` names every latched limit
whose condition has cleared). ``command/ack`` is written only by the
interface agent, after it has verified the operator's signed ``operator/ack``
(:mod:`agents.interface`); ``by`` is then the authenticated signer. An acknowledgement while a condition holds is
refused with a ``safety.ack_refused`` event that says why.

**Overrides.** On entering ``hold``: ``depth`` = the current depth (never
deeper than ``max_depth.limit_m - 2 x hysteresis_m``, so that holding
clears the condition), ``heading`` = the current
heading, ``speed`` = ``hold_speed_m_s``, ``north``/``east`` = the current
position (``hold_position``). On entering ``surface``: ``depth`` = 0, the
held heading, ``speed`` = ``surface_speed_m_s``. ``all_stop`` has no
override: the action agents command their safe state.

The speeds and ``hold_position`` suit the kind of vehicle, so each vehicle
plug-in declares its own (``Vehicle.safety_defaults``); the runtime gives
them to the envelope where the mission does not. A hovering vehicle (the
OpenROV) stops and holds its station (speeds 0, ``hold_position``) and
surfaces by heave thrust on the depth setpoint. A torpedo keeps way on, with
no station: its fins steer and hold depth only through the water. The
``torpedo``'s 9 N of buoyancy (B = 308 N > W = 299 N) needs about 1 m/s to
be held down (hold and surface at 1.0 m/s); the ``remus100`` holds and
surfaces at 1.5 m/s. The parameters' own defaults (0, 0, a station) are the
hovering vehicle's.

**Events.** ``safety.<limit>`` (warning for ``warn``, critical for the others)
whenever a limit's level rises; ``safety.cleared`` (info) when a condition
clears (the level drops for ``warn``; a latched one awaits acknowledgement);
``safety.acknowledged``; ``safety.ack_refused`` (warning).

**Bad input.** Samples are validated on the bus (a malformed payload never
reaches the envelope); a representation value that is missing, not a number
or not finite is treated as no measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat, field_validator, model_validator

from eaauvs import Agent, Params
from eaauvs import (SAFETY_LEVELS, Acknowledge, BatterySample, Event, LeakSample, Representation, SafetyLevel,
                    SafetyState)

__all__ = ["SafetyEnvelope", "SafetyParams", "MaxDepth", "Region", "MinAltitude", "MissionTime", "Leak", "Battery",
           "Adhesion"]

Response = Literal["hold", "surface", "all_stop"]
RANK: dict[str, int] = {level: i for i, level in enumerate(SAFETY_LEVELS)}
OVERRIDE_LEVELS = ("hold", "surface")
EPS = 1e-9  # s: persistence windows are compared on float times


# -- parameters ------------------------------------------------------------------------------------

class MaxDepth(Params):
    """Maximum depth. ``max_depth: 30`` is short for ``{limit_m: 30}``."""

    limit_m: PositiveFloat = Field(description="m below the surface: beyond it, `response`")
    warn_m: PositiveFloat | None = Field(None, description="m; warn beyond it (default 90 % of limit_m)")
    margin_m: PositiveFloat | None = Field(1.0, description="m beyond limit_m at which `severe` applies at once "
                                           "(none: only by escalation)")
    hysteresis_m: PositiveFloat = Field(0.5, description="m; a stage clears this far back inside its threshold")
    persist_s: NonNegativeFloat = Field(1.0, description="s a threshold must be exceeded before its response")
    response: Response = Field("hold", description="at limit_m")
    severe: Response = Field("surface", description="beyond limit_m + margin_m, or after escalate_after_s")
    escalate_after_s: PositiveFloat | None = Field(30.0, description="s `response` may last with the limit still "
                                                   "exceeded before `severe` (none: never)")
    lost_s: PositiveFloat | None = Field(3.0, description="s without any valid depth estimate (depth or navigation), "
                                         "once one was seen, before `lost_response` (none: not watched)")
    lost_response: Response = Field("surface", description="when the depth estimate is lost")

    @model_validator(mode="after")
    def _order(self) -> "MaxDepth":
        if self.warn_m is not None and self.warn_m >= self.limit_m:
            raise ValueError(f"warn_m ({self.warn_m:g} m) must be shallower than limit_m ({self.limit_m:g} m)")
        return self


class Region(Params):
    """The operating region in NED: a box (``north_m`` and/or ``east_m`` bounds) or a circle."""

    north_m: tuple[float, float] | None = Field(None, description="m, (min, max) north")
    east_m: tuple[float, float] | None = Field(None, description="m, (min, max) east")
    centre_m: tuple[float, float] | None = Field(None, description="m, (north, east) of a circular region")
    radius_m: PositiveFloat | None = Field(None, description="m, radius of the circular region")
    warn_m: NonNegativeFloat | None = Field(5.0, description="m inside the boundary at which to warn (none: no warning)")
    margin_m: PositiveFloat | None = Field(10.0, description="m outside at which `severe` applies at once")
    hysteresis_m: PositiveFloat = Field(2.0, description="m; a stage clears this far back inside its threshold")
    persist_s: NonNegativeFloat = Field(1.0, description="s outside before the response (MOOS-IvP OpRegion: 0.5 s)")
    response: Response = Field("hold", description="outside the boundary")
    severe: Response = Field("surface", description="beyond margin_m, or after escalate_after_s")
    escalate_after_s: PositiveFloat | None = Field(30.0, description="s `response` may last outside before `severe`")

    @model_validator(mode="after")
    def _shape(self) -> "Region":
        box = self.north_m is not None or self.east_m is not None
        circle = self.centre_m is not None or self.radius_m is not None
        if box == circle:
            raise ValueError("give either north_m/east_m bounds or centre_m and radius_m")
        if circle and (self.centre_m is None or self.radius_m is None):
            raise ValueError("a circular region needs both centre_m and radius_m")
        for name in ("north_m", "east_m"):
            bounds = getattr(self, name)
            if bounds is not None and not bounds[0] < bounds[1]:
                raise ValueError(f"{name}: (min, max) with min < max, got {bounds}")
        return self

    def describe(self) -> str:
        """The boundary in words, e.g. 'north -50 to 300 m, east -50 to 150 m'."""
        if self.centre_m is not None and self.radius_m is not None:
            return f"within {self.radius_m:g} m of N {self.centre_m[0]:g} m, E {self.centre_m[1]:g} m"
        return ", ".join(f"{axis} {b[0]:g} to {b[1]:g} m" for axis, b in (("north", self.north_m), ("east", self.east_m))
                         if b is not None)

    def distance(self, north: float, east: float) -> float:
        """Signed distance to the boundary, m: positive outside (the largest excess over a bound)."""
        if self.centre_m is not None and self.radius_m is not None:
            return math.hypot(north - self.centre_m[0], east - self.centre_m[1]) - self.radius_m
        d = -math.inf
        for bounds, v in ((self.north_m, north), (self.east_m, east)):
            if bounds is not None:
                d = max(d, bounds[0] - v, v - bounds[1])
        return d


class MinAltitude(Params):
    """Minimum altitude above the bottom. ``min_altitude: 2`` is short for ``{limit_m: 2}``."""

    limit_m: PositiveFloat = Field(description="m above the bottom: below it, `response`")
    warn_m: PositiveFloat | None = Field(None, description="m; warn below it (default 1.5 x limit_m)")
    hysteresis_m: PositiveFloat = Field(0.5, description="m; a stage clears this far back above its threshold")
    persist_s: NonNegativeFloat = Field(1.0, description="s below a threshold before its response")
    response: Response = Field("surface", description="below limit_m")


class MissionTime(Params):
    """Mission time on the mission clock. ``mission_time: 600`` is short for ``{limit_s: 600}``."""

    limit_s: PositiveFloat = Field(description="s since the mission started: then `response` (it never clears)")
    warn_s: PositiveFloat | None = Field(None, description="s; warn from then (default 90 % of limit_s)")
    response: Response = Field("surface", description="at limit_s")


class Leak(Params):
    """A leak in a dry housing. ``leak: true`` takes the defaults."""

    sensor: bool = Field(True, description="watch sensor/leak samples ('detected')")
    events: bool = Field(True, description="act on the diagnostic agent's danger.leak events at once")
    persist_s: NonNegativeFloat = Field(1.0, description="s of 'detected' samples before the response (two "
                                        "samples of a 1 Hz detector)")
    clear_s: NonNegativeFloat = Field(10.0, description="s dry (and since the last danger.leak) before the "
                                      "condition counts as cleared")
    response: Response = Field("surface", description="on a leak")


class OperatorLink(Params):
    """The operator's link while an operator holds control: the interface agent's ``danger.operator_link``
    (no heartbeat for ``operator_link_timeout``, or the console gone) brings the response, latched until an
    operator acknowledges. On by default; ``operator_link: false`` leaves the interface agent's own hold."""

    response: Response = Field("hold", description="on a lost operator link")


class Battery(Params):
    """State of charge (fraction, 0-1). ``battery: true`` takes the defaults."""

    warn_soc: float | None = Field(0.3, gt=0.0, le=1.0, description="fraction; warn below it")
    low_soc: float = Field(0.2, gt=0.0, le=1.0, description="fraction; below it, `response`")
    critical_soc: float = Field(0.1, gt=0.0, le=1.0, description="fraction; below it, `critical_response`")
    hysteresis_soc: PositiveFloat = Field(0.02, description="fraction; a stage clears this far above its threshold")
    persist_s: NonNegativeFloat = Field(5.0, description="s below a threshold (sag under load passes)")
    sensor: bool = Field(True, description="watch sensor/battery samples")
    events: bool = Field(True, description="act on danger.low_battery (warning: low, error: critical)")
    event_clear_s: NonNegativeFloat = Field(30.0, description="s after a danger.low_battery before that evidence "
                                            "alone no longer holds the condition")
    response: Response = Field("surface", description="below low_soc")
    critical_response: Response = Field("surface", description="below critical_soc")

    @model_validator(mode="after")
    def _order(self) -> "Battery":
        levels = [x for x in (self.warn_soc, self.low_soc, self.critical_soc) if x is not None]
        if levels != sorted(levels, reverse=True) or len(set(levels)) != len(levels):
            raise ValueError("thresholds must fall: warn_soc > low_soc > critical_soc")
        return self


class Adhesion(Params):
    """Loss of hull adhesion (the Searazor). ``adhesion: true`` takes the defaults."""

    events: bool = Field(True, description="act on the diagnostic agent's danger.adhesion events at once")
    max_hull_range_m: PositiveFloat | None = Field(None, description="m; the best hull 'range' rep beyond this "
                                                   "means the wheels are off the hull (none: events only)")
    hysteresis_m: PositiveFloat = Field(0.01, description="m back inside max_hull_range_m to clear")
    persist_s: NonNegativeFloat = Field(0.2, description="s beyond max_hull_range_m before the response")
    clear_s: NonNegativeFloat = Field(5.0, description="s since the last danger.adhesion before that evidence alone "
                                      "no longer holds the condition")
    response: Response = Field("all_stop", description="on loss of adhesion")


_SHORTHAND = {"max_depth": "limit_m", "min_altitude": "limit_m", "mission_time": "limit_s"}


def _or_number(schema: dict[str, Any]) -> None:
    """The JSON Schema of a limit that a number stands for (its limit_m or limit_s), as ``_shorthand`` takes it."""
    schema["anyOf"].insert(1, {"type": "number", "exclusiveMinimum": 0})


def _or_bool(schema: dict[str, Any]) -> None:
    """The JSON Schema of a limit that true (the defaults) or false (off) stands for, as ``_shorthand`` takes it."""
    schema["anyOf"].insert(1, {"type": "boolean"})


class SafetyParams(Params):
    """The limits (each optional) and how the overrides are made."""

    max_depth: MaxDepth | None = Field(None, description="maximum depth, m (a number is limit_m)",
                                       json_schema_extra=_or_number)
    region: Region | None = Field(None, description="operating region, NED m")
    min_altitude: MinAltitude | None = Field(None, description="minimum altitude, m (a number is limit_m)",
                                             json_schema_extra=_or_number)
    mission_time: MissionTime | None = Field(None, description="mission time, s (a number is limit_s)",
                                             json_schema_extra=_or_number)
    leak: Leak | None = Field(None, description="leak (true: the defaults)", json_schema_extra=_or_bool)
    battery: Battery | None = Field(None, description="state of charge (true: the defaults)",
                                    json_schema_extra=_or_bool)
    adhesion: Adhesion | None = Field(None, description="loss of hull adhesion (true: the defaults)",
                                      json_schema_extra=_or_bool)
    operator_link: OperatorLink | None = Field(OperatorLink(), description="a lost operator link (false: off)",
                                               json_schema_extra=_or_bool)
    operator_link_timeout: PositiveFloat = Field(2.0, description="s; an operator in control who sends no "
                                                 "heartbeat for this long loses control to the failsafe (the "
                                                 "interface agent's lease)")
    hold_speed_m_s: NonNegativeFloat = Field(0.0, description="m/s; speed override at hold: 0 for a hovering "
                                             "vehicle, a torpedo's speed that steers and holds its depth; "
                                             "where the mission gives none, the vehicle's (torpedo 1.0, "
                                             "remus100 1.5)")
    surface_speed_m_s: NonNegativeFloat = Field(0.0, description="m/s; speed override at surface; where the "
                                                "mission gives none, the vehicle's (torpedo 1.0, remus100 1.5, "
                                                "so that its planes steer it up)")
    hold_position: bool = Field(True, description="add north/east (the position at entry) to the hold override; "
                                "where the mission gives none, the vehicle's (torpedo, remus100: false)")
    max_age_s: PositiveFloat = Field(1.0, description="s; older representations are not used")

    @field_validator("max_depth", "min_altitude", "mission_time", "leak", "battery", "adhesion", "operator_link",
                     mode="before")
    @classmethod
    def _shorthand(cls, v: Any, info: Any) -> Any:
        if isinstance(v, bool):
            if info.field_name in _SHORTHAND:
                raise ValueError(f"expected a number or a mapping, got {v}")
            return {} if v else None
        if isinstance(v, (int, float)) and info.field_name in _SHORTHAND:
            return {_SHORTHAND[info.field_name]: v}
        return v


# -- the machinery ---------------------------------------------------------------------------------

@dataclass
class Stage:
    """One graded threshold of a limit: exceeded when ``sign * (value - threshold) >= 0``."""

    name: str
    level: SafetyLevel
    threshold: float
    sign: float = 1.0  # +1: beyond means above; -1: below
    hysteresis: float = 0.0
    persist_s: float = 0.0
    clear_s: float = 0.0
    unit: str = ""
    condition: Callable[[float], bool] | None = None  # a time-only condition (escalation), instead of a value
    # state
    onset: float | None = None  # since when the condition holds
    present: bool = False  # the condition holds (with hysteresis while in force)
    in_force: bool = False
    since: float = 0.0  # when it came into force
    clear_since: float | None = None
    raw: bool = False  # the value's verdict, kept while the value is unknown
    event_until: float = -math.inf  # an event holds the condition until then

    @property
    def latched(self) -> bool:
        return self.level != "warn"

    def exceeded(self, value: float) -> bool:
        return self.sign * (value - self.threshold) >= 0.0

    def inside_clear(self, value: float) -> bool:
        return self.sign * (value - self.threshold) < -self.hysteresis

    def update(self, t: float, value: float | None) -> None:
        """A new measurement ``value`` taken at ``t``, or (None) only the passing of time at ``t``.

        Persistence runs on the measurements' own times: a value is never
        counted again at a later tick, so a single glitch sample cannot
        complete a window by being re-read.
        """
        if self.condition is not None:
            self.raw = self.condition(t)
        elif value is not None:
            self.raw = not self.inside_clear(value) if self.in_force else self.exceeded(value)
        elif self.raw or not self.present:
            return  # nothing new; only an event's hold or a clearing delay can run out with time
        condition = self.raw or t < self.event_until
        if condition:
            self.clear_since = None
            if self.onset is None:
                self.onset = t
            self.present = True
            if not self.in_force and t - self.onset >= self.persist_s - EPS:
                self.in_force, self.since = True, t
            return
        self.onset = None
        if self.in_force and self.present:  # time hysteresis before the condition counts as cleared
            if self.clear_since is None:
                self.clear_since = t
            if t - self.clear_since < self.clear_s - EPS:
                return
        self.present = False
        if self.in_force and not self.latched:
            self.in_force = False

    def force(self, t: float, hold_s: float) -> None:
        """Evidence already debounced elsewhere (a danger event): in force now, present for ``hold_s``."""
        self.event_until = max(self.event_until, t + hold_s)
        self.present, self.clear_since = True, None
        if self.onset is None:
            self.onset = t
        if not self.in_force:
            self.in_force, self.since = True, t

    def release(self) -> None:
        self.in_force = False
        self.onset = None


@dataclass
class Limit:
    """A limit: a measurement and its stages, most severe last."""

    name: str
    quantity: str  # what is measured, for people: 'depth'
    unit: str
    measure: Callable[[float], tuple[float, str, float] | None]  # now -> (value, source, its time)
    stages: list[Stage]
    value: float | None = None
    source: str = ""
    reported: SafetyLevel = "nominal"
    events: dict[str, tuple[int, float]] = field(default_factory=dict)  # event key -> (stage index, hold s)
    show: Callable[[float], str] | None = None  # how to print the value, if not as a number
    clear_reported: bool = False  # the latched response's cleared condition has been announced
    measured: tuple[str, float] | None = None  # (source, time) of the last measurement used

    def update(self, now: float) -> None:
        m = self.measure(now)
        if m is not None and (m[1], m[2]) != self.measured:
            value, self.source, t = m
            self.value, self.measured = value, (m[1], t)
            for stage in self.stages:
                stage.update(t, value)
            return
        for stage in self.stages:
            stage.update(now, None)

    def signature(self) -> tuple[tuple[bool, bool], ...]:
        """(in force, present) of each stage: everything the reported level, holding and events depend on."""
        return tuple([(s.in_force, s.present) for s in self.stages])

    @property
    def level(self) -> SafetyLevel:
        level: SafetyLevel = "nominal"
        for stage in self.stages:
            if stage.in_force and RANK[stage.level] > RANK[level]:
                level = stage.level
        return level

    def latched_stages(self) -> list[Stage]:
        return [s for s in self.stages if s.in_force and s.latched]

    def holding(self) -> list[Stage]:
        """The latched stages whose condition still holds."""
        return [s for s in self.latched_stages() if s.present]

    def describe(self, stage: Stage | None = None) -> str:
        if self.value is None:
            v = "unknown"
        else:
            v = self.show(self.value) if self.show is not None else f"{self.value:.4g} {self.unit}".rstrip()
        text = f"{self.quantity} {v}" + (f" ({self.source})" if self.source else "")
        if stage is not None and stage.condition is None and self.show is None and math.isfinite(stage.threshold):
            rel = ">=" if stage.sign > 0 else "<="
            text += f" {rel} {stage.threshold:.4g} {self.unit}".rstrip()
        return text


    def clears(self, holding: list[Stage]) -> str:
        """When the holding stages will count as cleared, for people."""
        bounds = [s for s in holding if s.condition is None and math.isfinite(s.threshold)]
        if bounds and self.show is None:
            sign = bounds[0].sign
            clear = min(sign * (s.threshold - sign * s.hysteresis) for s in bounds) * sign
            return f"it clears {'below' if sign > 0 else 'above'} {clear:.4g} {self.unit}".rstrip()
        wait = max((s.clear_s for s in holding), default=0.0)
        if wait:
            return f"it clears after {wait:g} s without it"
        return "it has not cleared"


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def _level_severity(level: str) -> str:
    return "warning" if level == "warn" else "critical"


# -- the agent -------------------------------------------------------------------------------------

class SafetyEnvelope(Agent[SafetyParams]):
    """Operating limits with graded, latched responses (warn, hold, surface, all_stop) on ``safety/state``."""

    Params = SafetyParams
    loop = "slow"
    overrun = "skip"

    @classmethod
    def preflight_limits(cls, params: SafetyParams) -> list[Any]:
        """The limits a mission's targets must keep within, for eaauvs.preflight."""
        from eaauvs import preflight

        out = []
        if params.max_depth is not None:
            out.append(preflight.Limit("max_depth", ("max_depth",), value=params.max_depth.limit_m))
        if params.min_altitude is not None:
            out.append(preflight.Limit("min_altitude", ("min_altitude",), value=params.min_altitude.limit_m))
        if params.region is not None:
            out.append(preflight.Limit("region", ("region",), distance=params.region.distance,
                                       text=params.region.describe()))
        return out

    async def setup(self) -> None:
        ctx = self.ctx
        p = self.params
        self.limits: dict[str, Limit] = {}
        self.by_kind: dict[str, list[Limit]] = {}
        self.leak_sample: LeakSample | None = None
        self.battery_sample: BatterySample | None = None
        self.last_depth_t: float | None = None
        self.level: SafetyLevel = "nominal"
        self.override: dict[str, float] = {}
        self.held_heading: float | None = None
        self.published: tuple[Any, ...] | None = None
        saved = ctx.stash.get("safety")
        if saved is not None:
            # restarted after a crash: the limits (and their latched stages) are the ones in force before it
            self.limits, self.by_kind = saved["limits"], saved["by_kind"]
            latched = [n for n, lim in self.limits.items() if lim.latched_stages()]
            ctx.event("safety.restarted", "safety envelope restarted; latched responses kept: "
                      f"{', '.join(latched) or 'none'}", "warning", latched=latched)
        else:
            self._build(p)
            ctx.stash["safety"] = {"limits": self.limits, "by_kind": self.by_kind}
        kinds = sorted(self.by_kind)
        for kind in kinds:
            ctx.subscribe(f"rep/{kind}/**", Representation, callback=self._on_rep)
        if p.leak is not None and p.leak.sensor:
            ctx.subscribe("sensor/leak", LeakSample, callback=self._on_leak)
        if p.battery is not None and p.battery.sensor:
            ctx.subscribe("sensor/battery", BatterySample, callback=self._on_battery)
        if any(lim.events for lim in self.limits.values()):
            ctx.subscribe("event/danger", Event, callback=self._on_danger)
        ctx.subscribe("command/ack", Acknowledge, callback=self._on_ack)
        ctx.log.info("safety envelope: %s", ", ".join(self.limits) or "no limits")

    # -- building the limits ----------------------------------------------------------------------

    def _add(self, limit: Limit, kinds: tuple[str, ...] = ()) -> Limit:
        self.limits[limit.name] = limit
        for kind in kinds:
            self.by_kind.setdefault(kind, []).append(limit)
        return limit

    def _escalation(self, base: Stage, after_s: float | None, level: SafetyLevel) -> Stage | None:
        if after_s is None:
            return None
        return Stage("escalation", level, after_s, unit="s",
                     condition=lambda t: base.in_force and base.present and t - base.since >= after_s - EPS)

    def _build(self, p: SafetyParams) -> None:
        if (d := p.max_depth) is not None:
            warn = d.warn_m if d.warn_m is not None else 0.9 * d.limit_m
            stages = [Stage("warn", "warn", warn, 1.0, d.hysteresis_m, d.persist_s, unit="m"),
                      Stage("limit", d.response, d.limit_m, 1.0, d.hysteresis_m, d.persist_s, unit="m")]
            if d.margin_m is not None:
                stages.append(Stage("margin", d.severe, d.limit_m + d.margin_m, 1.0, d.hysteresis_m, d.persist_s,
                                    unit="m"))
            if (esc := self._escalation(stages[1], d.escalate_after_s, d.severe)) is not None:
                stages.append(esc)
            self._add(Limit("max_depth", "depth", "m", self._depth, stages), ("depth", "navigation"))
            if d.lost_s is not None:
                self._add(Limit("depth_estimate", "time without a depth estimate", "s", self._depth_age,
                                [Stage("lost", d.lost_response, d.lost_s, 1.0, 0.5 * d.lost_s, unit="s")]))
        if (r := p.region) is not None:
            stages = []
            if r.warn_m is not None:
                stages.append(Stage("warn", "warn", -r.warn_m, 1.0, r.hysteresis_m, r.persist_s, unit="m"))
            stages.append(Stage("boundary", r.response, 0.0, 1.0, r.hysteresis_m, r.persist_s, unit="m"))
            base = stages[-1]
            if r.margin_m is not None:
                stages.append(Stage("margin", r.severe, r.margin_m, 1.0, r.hysteresis_m, r.persist_s, unit="m"))
            if (esc := self._escalation(base, r.escalate_after_s, r.severe)) is not None:
                stages.append(esc)
            self._add(Limit("region", "distance outside the region", "m", self._region, stages), ("navigation",))
        if (a := p.min_altitude) is not None:
            warn = a.warn_m if a.warn_m is not None else 1.5 * a.limit_m
            self._add(Limit("min_altitude", "altitude", "m", self._altitude, [
                Stage("warn", "warn", warn, -1.0, a.hysteresis_m, a.persist_s, unit="m"),
                Stage("limit", a.response, a.limit_m, -1.0, a.hysteresis_m, a.persist_s, unit="m")]), ("altitude",))
        if (m := p.mission_time) is not None:
            warn = m.warn_s if m.warn_s is not None else 0.9 * m.limit_s
            self._add(Limit("mission_time", "mission time", "s", lambda t: (t, "mission clock", t), [
                Stage("warn", "warn", min(warn, m.limit_s), unit="s"), Stage("limit", m.response, m.limit_s, unit="s")]))
        if (lk := p.leak) is not None:
            limit = self._add(Limit("leak", "leak detector", "", self._leak, [
                Stage("wet", lk.response, 0.5, persist_s=lk.persist_s, clear_s=lk.clear_s)],
                show=lambda v: "wet" if v > 0.5 else "dry"))
            if lk.events:
                limit.events["danger.leak"] = (0, lk.clear_s)
        if (ol := p.operator_link) is not None:
            limit = self._add(Limit("operator_link", "operator link", "", lambda t: (0.0, "linked", t), [
                Stage("lost", ol.response, 0.5)], show=lambda v: "lost" if v > 0.5 else "linked"))
            limit.events["danger.operator_link"] = (0, 0.0)  # latched at once; clears as soon as it is acknowledged
        if (b := p.battery) is not None:
            stages = [Stage("low", b.response, b.low_soc, -1.0, b.hysteresis_soc, b.persist_s),
                      Stage("critical", b.critical_response, b.critical_soc, -1.0, b.hysteresis_soc, b.persist_s)]
            if b.warn_soc is not None:
                stages.insert(0, Stage("warn", "warn", b.warn_soc, -1.0, b.hysteresis_soc, b.persist_s))
            limit = self._add(Limit("battery", "state of charge", "", self._battery, stages))
            if b.events:
                offset = 1 if b.warn_soc is not None else 0
                limit.events["danger.low_battery/warning"] = (offset, b.event_clear_s)
                limit.events["danger.low_battery/error"] = (offset + 1, b.event_clear_s)
        if (ad := p.adhesion) is not None:
            limit = self._add(Limit("adhesion", "hull range", "m", self._hull_range, [
                Stage("off", ad.response, ad.max_hull_range_m if ad.max_hull_range_m is not None else math.inf, 1.0,
                      ad.hysteresis_m, ad.persist_s, clear_s=0.0, unit="m")]),
                ("range",) if ad.max_hull_range_m is not None else ())
            if ad.events:
                limit.events["danger.adhesion"] = (0, ad.clear_s)

    # -- measurements -----------------------------------------------------------------------------

    def _rep_value(self, kind: str, name: str) -> tuple[float, Representation] | None:
        """The named field of the best valid, fresh representation of ``kind``, if it is a finite number."""
        rep = self.ctx.reps.best(kind, max_age=self.params.max_age_s)  # type: ignore[attr-defined]
        if rep is None:
            return None
        x = _number(rep.value.get(name))
        return None if x is None else (x, rep)

    def current_depth(self) -> tuple[float, str, float] | None:
        """The best valid depth rep, else the navigation estimate (a stuck pressure sensor is invalidated)."""
        found = self._rep_value("depth", "depth")
        if found is not None:
            return found[0], f"depth/{found[1].source}", found[1].stamp
        found = self._rep_value("navigation", "z")
        if found is not None:
            return found[0], f"navigation/{found[1].source}, depth invalid", found[1].stamp
        return None

    def current_heading(self) -> float | None:
        for kind, name in (("heading", "heading"), ("navigation", "psi"), ("attitude", "psi")):
            found = self._rep_value(kind, name)
            if found is not None:
                return found[0]
        return None

    def _depth(self, t: float) -> tuple[float, str, float] | None:
        found = self.current_depth()
        if found is not None:
            self.last_depth_t = t
        return found

    def _depth_age(self, t: float) -> tuple[float, str, float] | None:
        if self.last_depth_t is None:
            return None  # armed once a first estimate has been seen
        return t - self.last_depth_t, "depth and navigation", t

    def _region(self, t: float) -> tuple[float, str, float] | None:
        nav = self.ctx.reps.best("navigation", max_age=self.params.max_age_s)  # type: ignore[attr-defined]
        if nav is None:
            return None
        x, y = _number(nav.value.get("x")), _number(nav.value.get("y"))
        if x is None or y is None:
            return None
        return (self.params.region.distance(x, y), f"at N {x:.1f} m, E {y:.1f} m",  # type: ignore[attr-defined]
                nav.stamp)

    def _altitude(self, t: float) -> tuple[float, str, float] | None:
        found = self._rep_value("altitude", "altitude")
        return None if found is None else (found[0], f"altitude/{found[1].source}", found[1].stamp)

    def _hull_range(self, t: float) -> tuple[float, str, float] | None:
        found = self._rep_value("range", "range")
        return None if found is None else (found[0], f"range/{found[1].source}", found[1].stamp)

    def _leak(self, t: float) -> tuple[float, str, float] | None:
        s = self.leak_sample
        if s is None:
            return None
        return (1.0 if s.detected else 0.0), f"probe {s.probe_voltage:.2f} V", s.t

    def _battery(self, t: float) -> tuple[float, str, float] | None:
        s = self.battery_sample
        if s is None:
            return None
        return s.soc, f"{s.voltage:.2f} V", s.t

    # -- inputs -----------------------------------------------------------------------------------

    def _on_rep(self, key: str, rep: Representation) -> None:
        limits = self.by_kind.get(rep.kind, ())
        if not limits:
            return
        now = self.ctx.now()
        before = [limit.signature() for limit in limits]
        for limit in limits:
            limit.update(now)
        # what _publish reports (levels, events, the state) follows from the stages' in_force and present
        # alone: when none of these limits' changed, it would publish nothing, so it is not asked
        if any(limit.signature() != b for limit, b in zip(limits, before)):
            self._publish(now, tick=False)

    def _on_leak(self, key: str, sample: LeakSample) -> None:
        self.leak_sample = sample
        now = self.ctx.now()
        self.limits["leak"].update(now)
        self._publish(now, tick=False)

    def _on_battery(self, key: str, sample: BatterySample) -> None:
        self.battery_sample = sample
        now = self.ctx.now()
        self.limits["battery"].update(now)
        self._publish(now, tick=False)

    def _on_danger(self, key: str, event: Event) -> None:
        now = self.ctx.now()
        for limit in self.limits.values():
            hit = limit.events.get(event.kind) or limit.events.get(f"{event.kind}/{event.severity}")
            if hit is not None:
                index, hold_s = hit
                value = event.data.get("soc") if limit.name == "battery" else None
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    # one set of battery thresholds, the envelope's: the event's state of charge says which of
                    # its stages it reaches, whatever level the diagnostic agent raised it at
                    reached = [i for i, st in enumerate(limit.stages) if st.exceeded(float(value))]
                    if not reached:
                        continue
                    index = min(index, max(reached))
                limit.stages[index].force(now, hold_s)
                limit.source = f"{event.kind} from {event.source}"
        self._publish(now, tick=False)

    def _on_ack(self, key: str, ack: Acknowledge) -> None:
        ctx = self.ctx
        now = ctx.now()
        for limit in self.limits.values():
            limit.update(now)
        named = ack.limits or [n for n, lim in self.limits.items() if lim.latched_stages()]
        released, refused = [], []
        for name in named:
            limit = self.limits.get(name)
            if limit is None:
                refused.append(f"{name}: no such limit (the limits: {', '.join(self.limits) or 'none'})")
                continue
            latched = limit.latched_stages()
            if not latched:
                if ack.limits:
                    refused.append(f"{name}: nothing latched")
                continue
            holding = limit.holding()
            if holding:
                refused.append(f"{name}: the condition still holds, {limit.describe()}; {limit.clears(holding)}")
                continue
            for stage in latched:
                stage.release()
            released.append(name)
        if released:
            ctx.event("safety.acknowledged", f"{ack.by} acknowledged {', '.join(released)}", "info",
                      by=ack.by, limits=released, note=ack.text)  # type: ignore[arg-type]
        if refused:
            ctx.event("safety.ack_refused", f"acknowledgement by {ack.by} refused: " + "; ".join(refused), "warning",
                      by=ack.by, limits=list(ack.limits), reasons=refused)  # type: ignore[arg-type]
        if not released and not refused:
            ctx.event("safety.acknowledged", f"{ack.by} acknowledged; nothing was latched", "info",
                      by=ack.by, limits=[])
        self._publish(now, tick=False)

    # -- the tick ---------------------------------------------------------------------------------

    def step(self) -> None:
        now = self.ctx.now()
        for limit in self.limits.values():
            limit.update(now)
        self._publish(now, tick=True)

    def _publish(self, now: float, *, tick: bool) -> None:
        """Report each limit's changes, set the level and the override; publish on change or on a tick."""
        ctx = self.ctx
        for limit in self.limits.values():
            level = limit.level
            if RANK[level] > RANK[limit.reported]:
                stage = max((s for s in limit.stages if s.in_force), key=lambda s: RANK[s.level])
                ctx.event(f"safety.{limit.name}", f"{limit.name}: {level}: {limit.describe(stage)}"
                          + (f" for {stage.persist_s:g} s" if stage.persist_s else ""), _level_severity(level),
                          limit=limit.name, level=level, previous=limit.reported, stage=stage.name,
                          value=limit.value, threshold=stage.threshold if math.isfinite(stage.threshold) else None,
                          onset=stage.onset, persist_s=stage.persist_s)
            elif RANK[level] < RANK[limit.reported]:
                ctx.event("safety.cleared", f"{limit.name}: {limit.reported} cleared ({limit.describe()}); now "
                          f"{level}", "info", limit=limit.name, level=level, previous=limit.reported)
            if limit.holding():
                limit.clear_reported = False
            elif level != "nominal" and limit.latched_stages() and not limit.clear_reported:
                limit.clear_reported = True
                ctx.event("safety.cleared", f"{limit.name}: condition cleared ({limit.describe()}); "
                          f"{level} stays until acknowledged (operator/ack)", "info",
                          limit=limit.name, level=level, awaiting_ack=True)
            limit.reported = level
        level: SafetyLevel = "nominal"
        for limit in self.limits.values():
            if RANK[limit.level] > RANK[level]:
                level = limit.level
        if level != self.level:
            self._enter(level)
        latched = self._latched()
        state_key = (self.level, tuple(sorted(self.override.items())), latched,
                     tuple((n, lim.level, bool(lim.holding())) for n, lim in self.limits.items()))
        if not tick and state_key == self.published:
            return
        self.published = state_key
        ctx.publish("safety/state", SafetyState(t=now, level=self.level, reasons=self._reasons(),
                                                latched=list(latched), override=dict(self.override)))

    def _reasons(self) -> list[str]:
        out = []
        for limit in self.limits.values():
            level = limit.level
            if level == "nominal":
                continue
            text = f"{limit.name}: {level}: {limit.describe()}"
            if limit.latched_stages() and not limit.holding():
                text += "; cleared, awaiting acknowledgement"
            out.append(text)
        return out

    def _latched(self) -> tuple[str, ...]:
        return tuple(name for name, limit in self.limits.items() if limit.latched_stages())

    def _enter(self, level: SafetyLevel) -> None:
        """The override for a new level, from the representations at this instant."""
        p = self.params
        previous = self.level
        self.level = level
        if level not in OVERRIDE_LEVELS:
            self.override = {}
            self.held_heading = None
            return
        if previous not in OVERRIDE_LEVELS or self.held_heading is None:
            self.held_heading = self.current_heading()
        override: dict[str, float] = {}
        if self.held_heading is not None:
            override["heading"] = self.held_heading
        if level == "surface":
            override["depth"] = 0.0
            override["speed"] = p.surface_speed_m_s
        else:
            override["speed"] = p.hold_speed_m_s
            depth = self.current_depth()
            if depth is not None:
                z = max(0.0, depth[0])
                if p.max_depth is not None:  # hold inside the envelope, clear of the hysteresis band
                    z = min(z, max(0.0, p.max_depth.limit_m - 2.0 * p.max_depth.hysteresis_m))
                override["depth"] = z
            if p.hold_position:
                nav = self.ctx.reps.best("navigation", max_age=p.max_age_s)
                if nav is not None:
                    x, y = _number(nav.value.get("x")), _number(nav.value.get("y"))
                    if x is not None and y is not None:
                        override["north"], override["east"] = x, y
        self.override = override
