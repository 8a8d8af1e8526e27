"""Velocity over the ground from a Doppler velocity log, with confidence from its range of validity.

Each DVL sample with bottom lock becomes a ``velocity`` representation
{u, v, w}: the body-frame velocity over the ground (m/s), as the DVL
measures it. A component beyond the DVL's rated ``max_speed`` is
impossible and the sample is discarded by ``admit``.

Without bottom lock the agent publishes, for every such sample, a
representation with ``valid=False``, reason "no bottom lock", confidence 0
and the value {u: None, v: None, w: None}, so the diagnostic agent and the
representation database see the loss sample by sample; on the transitions
(lock lost, lock regained) it also emits a ``perception.bottom_lock`` info
event. Consumers taking ``reps.best("velocity")`` never get these.

The confidence is the product of two evaluation parameters (see the class).
"""

from __future__ import annotations

import math
from typing import ClassVar

from pydantic import Field, NonNegativeFloat, PositiveFloat

from eaauvs import DvlSample, PerceptionAgent, PerceptionParams, acquisition_context


__all__ = ["VelocityFromDvl", "VelocityParams", "NO_LOCK"]

NO_LOCK = "no bottom lock"


class VelocityParams(PerceptionParams):
    min_altitude_m: NonNegativeFloat = Field(0.5, description="m; the DVL's lowest altitude for lock")
    max_altitude_m: PositiveFloat = Field(80.0, description="m; the DVL's highest altitude for lock")
    near_margin_m: PositiveFloat = Field(0.5, description="m above min_altitude_m over which confidence rises")
    far_fraction: float = Field(0.15, gt=0.0, le=1.0, description="fraction of max_altitude_m below it over "
                                "which confidence falls")
    max_speed: PositiveFloat = Field(5.0, description="m/s; the DVL's rated velocity per axis")
    speed_fraction: float = Field(0.2, gt=0.0, le=1.0, description="fraction of max_speed below it over which "
                                  "confidence falls")


class VelocityFromDvl(PerceptionAgent[VelocityParams]):
    """Turns DVL samples into 'velocity' {u, v, w} representations; invalid without bottom lock.

    Confidence, the product of:

        c_alt   = clip(min((h - h_min) / near_margin, (h_max - h) / (far_fraction h_max)), 0, 1)
                  h = the altitude the DVL reports (else the best ``altitude`` representation);
                  1 inside [h_min, h_max], 0 at its ends, where the lock is marginal. A locked
                  sample without any altitude has only the lock as evidence: c_alt = 1.
        c_speed = clip((v_max - |v|) / (speed_fraction v_max), 0, 1)
                  the Doppler's rated speed: 1 up to (1 - speed_fraction) v_max, 0 at v_max
    """

    Params = VelocityParams
    kinds = ("velocity",)
    sensor = "dvl"
    sample_model = DvlSample
    cost_s: ClassVar[float] = 4e-5  # measured in a mission, publishing included: 35-45 us a sample

    async def prepare(self) -> None:
        self.locked: bool | None = None
        self.had_lock = False
        self.unlocked_samples = 0
        self.t_prev: float | None = None

    def on_sample(self, sample: DvlSample) -> None:
        p = self.params
        ctx = self.ctx
        t = sample.t
        if self.t_prev is not None and t <= self.t_prev:
            return
        if sample.velocity is not None and not self.admit(
                [(name, c, -p.max_speed, p.max_speed) for name, c in zip(("u", "v", "w"), sample.velocity)]
                + [("altitude", sample.altitude, 0.0, math.inf)]):
            return
        self.t_prev = t
        locked = sample.bottom_lock and sample.velocity is not None
        if locked != self.locked:
            if self.locked is not None or not locked:
                if locked:
                    what = "regained" if self.had_lock else "acquired"
                else:
                    what = "lost" if self.locked is not None else "absent at the start"
                ctx.event("perception.bottom_lock", f"{ctx.name}: bottom lock {what}", "info", agent=ctx.name,
                          locked=locked)
            self.locked = locked
            self.had_lock = self.had_lock or locked
        if not locked:
            self.unlocked_samples += 1
            ctx.represent("velocity", {"u": None, "v": None, "w": None}, 0.0, acquisition_context(ctx.reps, t),
                          valid=False, reason=NO_LOCK)
            return
        u, v, w = sample.velocity  # type: ignore[misc]
        altitude = sample.altitude
        if altitude is None:
            rep = ctx.reps.best("altitude", max_age=1.0)
            altitude = float(rep.value["altitude"]) if rep is not None else None  # type: ignore[arg-type]
        c_alt = 1.0
        if altitude is not None:
            c_alt = min(1.0, max(0.0, min((altitude - p.min_altitude_m) / p.near_margin_m,
                                          (p.max_altitude_m - altitude) / (p.far_fraction * p.max_altitude_m))))
        speed = math.sqrt(u * u + v * v + w * w)
        c_speed = min(1.0, max(0.0, (p.max_speed - speed) / (p.speed_fraction * p.max_speed)))
        ctx.represent("velocity", {"u": u, "v": v, "w": w}, c_alt * c_speed,
                      acquisition_context(ctx.reps, t, altitude=altitude))
