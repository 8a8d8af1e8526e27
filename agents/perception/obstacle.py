"""An obstacle ahead, from a forward-looking echo sounder, with confidence from its range of validity.

Each ping on ``sensor/<sensor>`` (``sonar_forward`` by default) becomes an
``obstacle`` representation. Its value::

    range                 m along the beam to the first echo, or None: nothing within max_range_m
    closing_speed         m/s at which that range shrinks (positive closing), or None
    time_to_collision     s, range / closing_speed while closing, or None
    closing_from          "velocity" (the vehicle's velocity over the ground along the beam),
                          "range_rate" (the slope of the recent echoes) or None
    bearing               rad, the beam's azimuth in the body frame (0 straight ahead, + starboard)
    bearing_ned           rad, that azimuth from north (psi + bearing), when the attitude is known
    echoes                echoes among the pings of the last ``window_s``

A ping without an echo is no fault of the sensor here (open water ahead):
it is published, valid, with ``range`` None and a confidence that says how
steadily the water ahead has been clear. So the stream never falls silent
and a consumer can tell "clear ahead" from "no sonar". A range outside
[0, ``max_range_m``] is impossible for the sensor and discarded by ``admit``.

**Closing speed.** An obstacle is fixed unless it is a vessel or a fish, so
the preferred estimate is the vehicle's own velocity over the ground along
the beam, v_b . d_b, from the freshest valid ``velocity`` representation
(the DVL's, body frame); without one (an OpenROV has no DVL), the slope of a
least-squares line through the echoes of the last ``rate_window_s`` that
agree with the track (at least ``rate_min_echoes``), i.e. -dr/dt.

The confidence is the product of three evaluation parameters (see the class).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, ClassVar

from pydantic import Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator

from eaauvs import PerceptionAgent, PerceptionParams, SonarSample, acquisition_context


__all__ = ["ObstacleFromSonar", "ObstacleParams", "KIND"]

KIND = "obstacle"
MIN_CLOSING_M_S = 0.02  # below this the range is not shrinking: no time to collision


class ObstacleParams(PerceptionParams):
    sensor: str = Field("sonar_forward", pattern=r"^[A-Za-z0-9_-]+$", description="the sensor's name "
                        "(sensor/<name>)")
    direction_body: tuple[float, float, float] = Field((1.0, 0.0, 0.0), description="beam axis, body frame")
    min_range_m: NonNegativeFloat = Field(0.3, description="m; the sonar's shortest range")
    max_range_m: PositiveFloat = Field(50.0, description="m; the sonar's longest range")
    near_margin_m: PositiveFloat = Field(0.2, description="m above min_range_m over which confidence rises")
    far_fraction: float = Field(0.15, gt=0.0, le=1.0, description="fraction of max_range_m below it over which "
                                "confidence falls")
    window_s: PositiveFloat = Field(1.0, description="s; the pings an echo must agree with")
    track_gate_m: PositiveFloat = Field(1.0, description="m; an echo within this of the track (the line through "
                                        "the recent echoes) agrees with it")
    track_gate_fraction: float = Field(0.05, ge=0.0, le=1.0, description="... plus this fraction of the range")
    rate_window_s: PositiveFloat = Field(2.0, description="s of echoes the range rate is fitted to")
    rate_min_echoes: PositiveInt = Field(5, ge=3, description="echoes the range rate needs")
    velocity_max_age_s: PositiveFloat = Field(1.0, description="s; an older velocity is not used")
    gap_tau_s: PositiveFloat = Field(1.0, description="s; the decay of confidence with the time since a ping")

    @model_validator(mode="after")
    def _check(self) -> "ObstacleParams":
        if self.max_range_m <= self.min_range_m:
            raise ValueError("max_range_m must exceed min_range_m")
        if not any(self.direction_body):
            raise ValueError("direction_body must not be zero")
        return self


def _line(points: list[tuple[float, float]]) -> tuple[float, float, float] | None:
    """Least-squares (slope, value at the last time, t_last) through (t, r) points; None with fewer than 2."""
    n = len(points)
    if n < 2:
        return None
    tm = sum(t for t, _ in points) / n
    rm = sum(r for _, r in points) / n
    stt = sum((t - tm) ** 2 for t, _ in points)
    if stt <= 0.0:
        return None
    k = sum((t - tm) * (r - rm) for t, r in points) / stt
    t_last = points[-1][0]
    return k, rm + k * (t_last - tm), t_last


class ObstacleFromSonar(PerceptionAgent[ObstacleParams]):
    """Turns forward sonar pings into 'obstacle' {range, closing_speed, time_to_collision, ...} representations.

    Confidence, the product of:

        c_range   = clip(min((r - r_min) / near_margin, (r_max - r) / (far_fraction r_max)), 0, 1)
                    (an echo; 1 inside the sensor's range, 0 at its ends)
        c_agree   = the fraction of the pings of the last ``window_s`` that agree with this one:
                    for an echo, echoes within the track gate of the track (the line through the
                    recent agreeing echoes, else the echo itself); for no echo, pings without one.
                    A lone echo from a fish among clear pings gets 1/N; a solid obstacle, 1.
        c_gap     = exp(-max(0, t - t_prev - dt) / gap_tau_s), dt the ping interval (lost pings)
    """

    Params = ObstacleParams
    kinds = (KIND,)
    sample_model = SonarSample
    cost_s: ClassVar[float] = 6e-5  # like altitude-from-sonar, with the track fit

    async def prepare(self) -> None:
        p = self.params
        self.samples = self.sample_subscription(f"sensor/{p.sensor}", SonarSample)
        self.pings: deque[tuple[float, float | None]] = deque()  # (t, range or None) over the windows
        self.t_prev: float | None = None
        self.period: float | None = None
        n = math.sqrt(sum(c * c for c in p.direction_body))
        self.beam = tuple(c / n for c in p.direction_body)
        self.bearing = math.atan2(self.beam[1], self.beam[0])

    def _track(self, t: float) -> list[tuple[float, float]]:
        """The recent echoes that agree with each other: the run of echoes, newest first, each within the gate."""
        p = self.params
        echoes = [(ts, r) for ts, r in self.pings if r is not None and ts >= t - p.rate_window_s]
        if not echoes:
            return []
        kept = [echoes[-1]]
        for ts, r in reversed(echoes[:-1]):
            fit = _line(kept) if len(kept) >= 3 else None
            ref = fit[1] + fit[0] * (ts - fit[2]) if fit is not None else kept[-1][1]
            if abs(r - ref) <= p.track_gate_m + p.track_gate_fraction * ref:
                kept.append((ts, r))
        kept.reverse()
        return kept

    def _closing(self, t: float, track: list[tuple[float, float]]) -> tuple[float | None, str | None]:
        p = self.params
        rep = self.ctx.reps.best("velocity", max_age=p.velocity_max_age_s)
        if rep is not None:
            v = rep.value
            try:
                u, vv, w = (float(v[k]) for k in ("u", "v", "w"))  # type: ignore[arg-type]
            except (KeyError, TypeError, ValueError):
                u = vv = w = math.nan
            if all(math.isfinite(c) for c in (u, vv, w)):
                return u * self.beam[0] + vv * self.beam[1] + w * self.beam[2], "velocity"
        if len(track) >= p.rate_min_echoes:
            fit = _line(track)
            if fit is not None:
                return -fit[0], "range_rate"
        return None, None

    def on_sample(self, sample: SonarSample) -> None:
        p = self.params
        ctx = self.ctx
        t, r = sample.t, sample.range
        if self.t_prev is not None and t <= self.t_prev:
            return
        if r is not None and not self.admit([("range", r, 0.0, p.max_range_m)]):
            return
        t_prev, self.t_prev = self.t_prev, t
        if t_prev is not None:
            dt = t - t_prev
            self.period = dt if self.period is None else min(self.period, dt)
        pings = self.pings
        pings.append((t, r))
        keep = max(p.window_s, p.rate_window_s)
        while pings and pings[0][0] <= t - keep:
            pings.popleft()
        recent = [(ts, x) for ts, x in pings if ts > t - p.window_s]
        period = self.period or 0.0
        c_gap = 1.0 if t_prev is None else math.exp(-max(0.0, t - t_prev - period) / p.gap_tau_s)
        att = ctx.reps.best("attitude", max_age=1.0)
        attitude = None
        if att is not None:
            v = att.value
            attitude = (float(v["phi"]), float(v["theta"]), float(v["psi"]))  # type: ignore[arg-type]
        value: dict[str, Any] = {"range": None, "closing_speed": None, "time_to_collision": None,
                                 "closing_from": None, "bearing": self.bearing,
                                 "bearing_ned": None if attitude is None else
                                 math.remainder(attitude[2] + self.bearing, math.tau),
                                 "echoes": sum(1 for _, x in recent if x is not None)}
        context = acquisition_context(ctx.reps, t, attitude=attitude)
        if r is None:
            c_agree = sum(1 for _, x in recent if x is None) / len(recent)
            ctx.represent(KIND, value, c_agree * c_gap, context)
            return
        track = self._track(t)
        fit = _line(track) if len(track) >= 3 else None
        gate = p.track_gate_m + p.track_gate_fraction * r
        agree = 0
        for ts, x in recent:
            if x is None:
                continue
            ref = fit[1] + fit[0] * (ts - fit[2]) if fit is not None else r
            agree += abs(x - ref) <= gate
        c_agree = agree / len(recent)
        c_range = min(1.0, max(0.0, min((r - p.min_range_m) / p.near_margin_m,
                                        (p.max_range_m - r) / (p.far_fraction * p.max_range_m))))
        closing, source = self._closing(t, track)
        value.update(range=r, closing_speed=closing, closing_from=source,
                     time_to_collision=r / closing if closing is not None and closing > MIN_CLOSING_M_S else None)
        ctx.represent(KIND, value, c_range * c_agree * c_gap, context)
