"""The latching machinery of the safety envelope: a :class:`Stage` is one graded threshold with persistence,
hysteresis and latching; a :class:`Limit` is a measurement and its stages, most severe last."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from eaauvs import SAFETY_LEVELS, SafetyLevel

RANK: dict[str, int] = {level: i for i, level in enumerate(SAFETY_LEVELS)}
EPS = 1e-9  # s: persistence windows are compared on float times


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
