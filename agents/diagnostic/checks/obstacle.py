"""``danger.obstacle`` from ``obstacle`` representations (obstacle-from-sonar on the forward sonar): a warning when
an echo is within ``obstacle_warning_range_m`` or ``obstacle_warning_ttc_s`` of collision, critical within the
critical thresholds, each after ``obstacle_persist`` s (one echo from a fish raises nothing; a lost ping keeps
the last echo's verdict for ``obstacle_hold_s``), cleared (``danger.obstacle_cleared``) once beyond
(1 + ``obstacle_hysteresis``) times the thresholds, or without an echo, for ``obstacle_clear_s``. Its data:
range_m, time_to_collision_s, closing_speed_m_s, bearing_rad (body), bearing_ned_rad."""

from __future__ import annotations

from typing import Callable

from eaauvs import Representation

from ..alarm import Alarm
from ..params import DiagnosticParams
from ..texts import explain_obstacle
from ..values import extract
from .base import Check, Evidence, Findings

__all__ = ["ObstacleCheck", "ObstacleLevel"]


class ObstacleLevel:
    """An obstacle ahead: the range (m) and time to collision (s) of ``obstacle`` representations.

    The condition of a level (warning, critical) holds when an echo is closer than ``range_m`` or its
    time to collision shorter than ``ttc_s``; once raised, it holds until both are beyond
    (1 + ``hysteresis``) times those (threshold hysteresis: a range hovering at the threshold does
    not toggle). A ping without an echo keeps the last echo's verdict for ``hold_s`` (one or two lost
    pings are not a clear sea); after that, with nothing ahead, the condition is false. The alarms'
    persistence does the rest: one echo from a fish is shorter than it.
    """

    def __init__(self, range_m: float, ttc_s: float, hysteresis: float, hold_s: float) -> None:
        self.range_m, self.ttc_s, self.hysteresis, self.hold_s = range_m, ttc_s, hysteresis, hold_s
        self.condition = False
        self.t_echo: float | None = None

    def feed(self, t: float, rng: float | None, ttc: float | None, raised: bool) -> bool:
        if rng is None:
            if self.t_echo is None or t - self.t_echo > self.hold_s:
                self.condition = False
            return self.condition
        self.t_echo = t
        scale = 1.0 + self.hysteresis if raised else 1.0
        self.condition = rng <= self.range_m * scale or (ttc is not None and ttc <= self.ttc_s * scale)
        return self.condition


class ObstacleCheck(Check):
    """The two levels of danger.obstacle, warning then critical, each with its alarm."""

    kinds = frozenset({"obstacle"})

    def __init__(self, p: DiagnosticParams, make_alarm: Callable[..., Alarm]) -> None:
        self.warning = ObstacleLevel(p.obstacle_warning_range_m, p.obstacle_warning_ttc_s, p.obstacle_hysteresis,
                                     p.obstacle_hold_s)
        self.critical = ObstacleLevel(p.obstacle_critical_range_m, p.obstacle_critical_ttc_s, p.obstacle_hysteresis,
                                      p.obstacle_hold_s)
        self.ahead = make_alarm("danger.obstacle", "obstacle ahead", p.obstacle_persist, p.obstacle_clear_s,
                                clear_event="danger.obstacle_cleared", explain=explain_obstacle)
        self.close = make_alarm("danger.obstacle", "obstacle ahead (critical)", p.obstacle_persist,
                                p.obstacle_clear_s, severity="critical", clear_event="danger.obstacle_cleared",
                                explain=explain_obstacle)

    def on_rep(self, t: float, arrival: float, rep: Representation) -> Findings:
        value = rep.value
        rng = extract(value, "range") if rep.valid else None
        ttc = extract(value, "time_to_collision") if rng is not None else None
        detail = {"range_m": rng, "time_to_collision_s": ttc, "closing_speed_m_s": extract(value, "closing_speed"),
                  "bearing_rad": extract(value, "bearing"), "bearing_ned_rad": extract(value, "bearing_ned"),
                  "echo_t": t, "source": rep.source}
        for level, alarm in ((self.warning, self.ahead), (self.critical, self.close)):
            # without an echo, the last echo's numbers stand
            yield Evidence(alarm, t, level.feed(t, rng, ttc, alarm.active), dict(detail) if rng is not None else None)
