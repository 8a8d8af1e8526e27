"""The safety envelope's limits as mission parameters: each limit's thresholds, stages and responses.

A mission's ``safety:`` section is a :class:`SafetyParams`; ``max_depth: 30`` and ``leak: true`` are
shorthands that the validators expand.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat, field_validator, model_validator

from eaauvs import Params

Response = Literal["hold", "surface", "all_stop"]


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


class BatteryLimits(Params):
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
    def _order(self) -> "BatteryLimits":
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
    battery: BatteryLimits | None = Field(None, description="state of charge (true: the defaults)",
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


