"""Altitude (or hull range) from a single-beam sonar, with confidence from its range of validity.

With ``kind: altitude`` (a down-looking altimeter) the range r along the
beam ``direction_body`` d_b becomes the height over a flat bottom,

    altitude = r (R d_b)_z / |d_b|,

R the body-to-NED rotation of the best ``attitude`` representation (level
when there is none); with ``kind: range`` (a range to the hull) r is
published as it is. Value: {altitude: m} or {range: m}.

A ping without an echo (``range`` None) is a dropout: counted, nothing
published; so is each ping missing from a silent gap (the ping interval is
the shortest seen between samples). A range outside [0, ``max_range_m``]
is impossible for the sensor and discarded by ``admit``.

The confidence is the product of four evaluation parameters (see the class).
"""

from __future__ import annotations

import math
from collections import deque
from typing import ClassVar, Literal

from pydantic import Field, NonNegativeFloat, PositiveFloat, model_validator

from eaauvs import PerceptionAgent, PerceptionParams, SonarSample, acquisition_context, rotation_zyx


__all__ = ["AltitudeFromSonar", "AltitudeParams"]


class AltitudeParams(PerceptionParams):
    kind: Literal["altitude", "range"] = Field("altitude", description="altitude: a down-looking altimeter "
                                               "(tilt-corrected); range: the raw range (to a hull)")
    sensor: str = Field("sonar", pattern=r"^[A-Za-z0-9_-]+$", description="the sensor's name (sensor/<name>)")
    min_range_m: NonNegativeFloat = Field(0.3, description="m; the sonar's shortest range")
    max_range_m: PositiveFloat = Field(30.0, description="m; the sonar's longest range")
    near_margin_m: PositiveFloat = Field(0.2, description="m above min_range_m over which confidence rises")
    far_fraction: float = Field(0.15, gt=0.0, le=1.0, description="fraction of max_range_m below it over which "
                                "confidence falls")
    direction_body: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description="beam axis, body frame")
    max_tilt_deg: float = Field(45.0, gt=0.0, le=90.0, description="deg; beam tilt at which c_tilt reaches 0")
    window_s: PositiveFloat = Field(5.0, description="s; the window of the dropout rate")
    gap_tau_s: PositiveFloat = Field(1.0, description="s; the decay of confidence with the time since an echo")

    @model_validator(mode="after")
    def _check(self) -> "AltitudeParams":
        if self.max_range_m <= self.min_range_m:
            raise ValueError("max_range_m must exceed min_range_m")
        if not any(self.direction_body):
            raise ValueError("direction_body must not be zero")
        return self


class AltitudeFromSonar(PerceptionAgent[AltitudeParams]):
    """Turns sonar pings into 'altitude' {altitude} (or 'range' {range}) representations.

    Confidence, the product of:

        c_range = clip(min((r - r_min) / near_margin, (r_max - r) / (far_fraction r_max)), 0, 1)
                  (1 inside the sensor's range, falling to 0 at its ends: ringing close in, a weak
                  echo far out)
        c_drop  = 1 - dropouts / pings over the last ``window_s`` (the PX4 error density)
        c_gap   = exp(-max(0, t - t_echo - dt) / ``gap_tau_s``)
                  t_echo = the previous echo, dt = the ping interval: 1 when no ping was lost
        c_tilt  = clip((cos(tilt) - cos(max_tilt)) / (1 - cos(max_tilt)), 0, 1), tilt = the beam's angle
                  from the vertical (altitude only: a tilted beam over a bottom that is not flat;
                  0.95 at 10 deg, 0 at ``max_tilt_deg``)
    """

    Params = AltitudeParams
    kinds = ("altitude", "range")
    sample_model = SonarSample
    cost_s: ClassVar[float] = 5e-5  # measured in a mission, publishing included: 50 us a ping

    async def prepare(self) -> None:
        p = self.params
        self.kinds = (p.kind,)  # this instance produces one of the two
        self.samples = self.sample_subscription(f"sensor/{p.sensor}", SonarSample)
        self.pings: deque[tuple[float, bool]] = deque()  # (t, echo) over the window
        self.dropouts = 0
        self.t_echo: float | None = None
        self.t_prev: float | None = None
        self.period: float | None = None  # the ping interval: the shortest seen
        n = math.sqrt(sum(c * c for c in p.direction_body))
        self.beam = tuple(c / n for c in p.direction_body)

    def on_sample(self, sample: SonarSample) -> None:
        p = self.params
        ctx = self.ctx
        t, r = sample.t, sample.range
        if self.t_prev is not None and t <= self.t_prev:
            return
        if r is not None and not self.admit([("range", r, 0.0, p.max_range_m)]):
            return
        pings = self.pings
        if self.t_prev is not None:
            dt = t - self.t_prev
            self.period = dt if self.period is None else min(self.period, dt)
            missed = min(int(p.window_s / self.period), round(dt / self.period) - 1)  # silent pings
            self.dropouts += max(0, missed)
            pings.extend((t - k * self.period, False) for k in range(missed, 0, -1))
        self.t_prev = t
        pings.append((t, r is not None))
        while pings and pings[0][0] <= t - p.window_s:
            pings.popleft()
        if r is None:
            self.dropouts += 1
            return
        t_echo, self.t_echo = self.t_echo, t
        c_range = min(1.0, max(0.0, min((r - p.min_range_m) / p.near_margin_m,
                                        (p.max_range_m - r) / (p.far_fraction * p.max_range_m))))
        c_drop = sum(1 for _, echo in pings if echo) / len(pings)
        period = self.period or 0.0
        c_gap = 1.0 if t_echo is None else math.exp(-max(0.0, t - t_echo - period) / p.gap_tau_s)
        confidence = c_range * c_drop * c_gap
        if p.kind == "range":
            ctx.represent("range", {"range": r}, confidence, acquisition_context(ctx.reps, t))
            return
        att = ctx.reps.best("attitude", max_age=1.0)
        attitude = None
        k_z = self.beam[2]
        if att is not None:
            v = att.value
            attitude = (float(v["phi"]), float(v["theta"]), float(v["psi"]))  # type: ignore[arg-type]
            k_z = float(rotation_zyx(*attitude)[2] @ self.beam)
        cos_max = math.cos(math.radians(p.max_tilt_deg))
        c_tilt = min(1.0, max(0.0, (k_z - cos_max) / (1.0 - cos_max)))
        altitude = r * k_z
        ctx.represent("altitude", {"altitude": altitude}, confidence * c_tilt,
                      acquisition_context(ctx.reps, t, attitude=attitude, altitude=altitude))
