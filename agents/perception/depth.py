"""Depth from pressure, with a spike gate on a constant-velocity prediction.

Conversion. The gauge pressure P = p - p_atm of a water column of density
rho(p) (EOS-80 at the agent's ``salinity_psu`` and ``temperature_c``, with
the compression of the column above) gives, from dP = rho g dz,

    z(P) = (1 / g) integral_0^P dp / rho(S, T, p)          (P >= 0)

by Simpson's rule over ``SIMPSON_INTERVALS`` pressure intervals (1/rho is
nearly linear in p: 4 intervals agree with 64 to 1e-7 m at 300 m). Above
the surface (P < 0) z = P / (rho(S, T, 0) g). A sample whose depth is not
finite or outside [``min_depth``, ``max_depth``] (the sensor's rated range)
is discarded by :meth:`~eaauvs._perception.PerceptionAgent.admit`, counted,
and reported.

Gate. A two-state Kalman filter (z, w), constant velocity driven by white
acceleration of std ``accel_std`` (Bar-Shalom's piecewise-constant white
acceleration model), measurement noise sigma_z = ``noise_pa`` / (rho g),
predicts each sample. The innovation nu = z - z_pred over its covariance S
gives the normalised innovation squared NIS = nu^2 / S. A sample with
NIS > ``gate_sigma``^2 (PX4 EKF2 gates at 5 sigma) is rejected: not
published, counted (``rejected``), reported by an ``perception.rejected``
info event (at most one a second); the filter only predicts over it. After
``max_rejections`` consecutive rejections the level shift is taken as real
(a step or a bias, which the diagnostic agent judges): the filter restarts
on the new sample, with an info event.

The confidence is the product of four evaluation parameters (see the class).
The value is {depth: the measured z (m, down), rate: the filter's w (m/s,
down)}; ``rate`` is the filter's estimate, not a difference of two samples.
"""

from __future__ import annotations

import math
from typing import ClassVar

from pydantic import Field, PositiveFloat, PositiveInt

from eaauvs import G, PerceptionAgent, PerceptionParams, PressureSample, acquisition_context, seawater_density


__all__ = ["DepthFromPressure", "DepthParams", "DepthGate", "pressure_to_depth"]

SIMPSON_INTERVALS = 4  # even
PA_PER_BAR = 1e5


class DepthParams(PerceptionParams):
    salinity_psu: float = Field(35.0, ge=0.0, le=45.0, description="PSU, for the EOS-80 density")
    temperature_c: float = Field(10.0, ge=-2.5, le=40.0, description="degC (IPTS-68), for the EOS-80 density")
    p_atm: PositiveFloat = Field(101_325.0, description="Pa, the pressure at the surface")
    g: PositiveFloat = Field(G, description="m/s^2")
    min_depth: float = Field(-1.0, le=0.0, description="m; shallower is impossible (the sensor is in air)")
    max_depth: PositiveFloat = Field(300.0, description="m; the sensor's rated range")
    noise_pa: PositiveFloat = Field(10.0, description="Pa (1 sigma), the sensor's noise and quantisation")
    accel_std: PositiveFloat = Field(0.5, description="m/s^2; white vertical acceleration of the prediction")
    initial_rate_std: PositiveFloat = Field(1.0, description="m/s (1 sigma) of the vertical speed at a (re)start")
    gate_sigma: PositiveFloat = Field(5.0, description="innovations beyond this many sigma are rejected")
    nis_scale: PositiveFloat = Field(9.0, description="k in exp(-NIS / 2k)")
    max_rejections: PositiveInt = Field(5, description="consecutive rejections after which the filter restarts")
    recovery_s: PositiveFloat = Field(1.0, description="s; time constant of the recovery after a rejection")
    age_half_life_s: PositiveFloat = Field(0.5, description="s; a sample this old scores half")
    restart_gap_s: PositiveFloat = Field(2.0, description="s; a longer gap between samples restarts the filter")


def pressure_to_depth(pressure: float, p: DepthParams) -> float:
    """z (m) from absolute pressure (Pa): integral of dp / (rho(S, T, p) g) over the gauge pressure."""
    gauge = pressure - p.p_atm
    if gauge <= 0.0:
        return gauge / (seawater_density(p.salinity_psu, p.temperature_c, 0.0) * p.g)
    n = SIMPSON_INTERVALS
    h = gauge / n
    total = 0.0
    for k in range(n + 1):
        w = 1.0 if k in (0, n) else (4.0 if k % 2 else 2.0)
        total += w / seawater_density(p.salinity_psu, p.temperature_c, k * h / PA_PER_BAR)
    return total * h / (3.0 * p.g)


class DepthGate:
    """The constant-velocity Kalman filter (z, w) and its innovation gate; pure arithmetic, no I/O."""

    def __init__(self, sigma_z: float, accel_std: float, gate_sigma: float) -> None:
        self.r = sigma_z * sigma_z
        self.q = accel_std * accel_std
        self.gate2 = gate_sigma * gate_sigma
        self.t: float | None = None
        self.z = self.w = 0.0
        self.pzz = self.pzw = self.pww = 0.0

    def start(self, t: float, z: float, speed_std: float) -> None:
        self.t, self.z, self.w = t, z, 0.0
        self.pzz, self.pzw, self.pww = self.r, 0.0, speed_std * speed_std

    def predict(self, t: float) -> tuple[float, float, float, float]:
        """(z, pzz, pzw, pww) predicted at t from the last accepted sample."""
        assert self.t is not None
        dt = t - self.t
        q = self.q
        pzz = self.pzz + 2.0 * dt * self.pzw + dt * dt * self.pww + q * dt ** 4 / 4.0
        pzw = self.pzw + dt * self.pww + q * dt ** 3 / 2.0
        pww = self.pww + q * dt * dt
        return self.z + dt * self.w, pzz, pzw, pww

    def innovation(self, t: float, z: float) -> float:
        """The NIS of a measurement z at t against the prediction."""
        z_pred, pzz, _, _ = self.predict(t)
        nu = z - z_pred
        return nu * nu / (pzz + self.r)

    def update(self, t: float, z: float) -> None:
        z_pred, pzz, pzw, pww = self.predict(t)
        s = pzz + self.r
        kz, kw = pzz / s, pzw / s
        nu = z - z_pred
        self.z, self.w = z_pred + kz * nu, self.w + kw * nu  # w is constant over the prediction
        self.pzz, self.pzw, self.pww = (1.0 - kz) * pzz, (1.0 - kz) * pzw, pww - kw * pzw
        self.t = t


class DepthFromPressure(PerceptionAgent[DepthParams]):
    """Turns pressure samples into 'depth' representations {depth, rate}, spikes gated out.

    Confidence, the product of four evaluation parameters, each in [0, 1]:

        c_innov = exp(-NIS / (2 k))          k = ``nis_scale`` (9: a 3-sigma innovation gives 0.61)
        c_track = 1 - 0.5 ** n               n = samples accepted since the filter (re)started
        c_gate  = 1 - exp(-(t - t_rej) / tau) t_rej = the last rejection, tau = ``recovery_s`` (1 if none)
        c_age   = 0.5 ** (age / h)           age = now - sample time, h = ``age_half_life_s``

    so a healthy sample scores about 0.95, the first after a spike about 0.1.
    """

    Params = DepthParams
    kinds = ("depth",)
    sensor = "pressure"
    sample_model = PressureSample
    cost_s: ClassVar[float] = 4e-5  # measured in a mission, publishing included: 40 us a sample

    async def prepare(self) -> None:
        p = self.params
        rho0 = seawater_density(p.salinity_psu, p.temperature_c, 0.0)
        self.gate = DepthGate(p.noise_pa / (rho0 * p.g), p.accel_std, p.gate_sigma)
        self.accepted = 0  # since the filter (re)started
        self.rejected = 0
        self.consecutive = 0
        self.last_rejection_t: float | None = None
        self._last_rejection_event = -math.inf

    def on_sample(self, sample: PressureSample) -> None:
        p = self.params
        ctx = self.ctx
        t = sample.t
        depth = pressure_to_depth(sample.pressure, p)
        if not self.admit([("depth", depth, p.min_depth, p.max_depth)]):
            return
        gate = self.gate
        if gate.t is not None and t <= gate.t:
            return  # not newer than what the filter holds: nothing to add
        restart = gate.t is None or t - gate.t > p.restart_gap_s
        nis = 0.0
        if not restart:
            nis = gate.innovation(t, depth)
            if nis > gate.gate2:
                self.consecutive += 1
                if self.consecutive < p.max_rejections:
                    self._reject(t, depth, nis)
                    return
                restart = True
                ctx.event("perception.restarted", f"{ctx.name}: {self.consecutive} consecutive pressure samples "
                          f"off the prediction; taking the new level {depth:.3f} m as real", "info",
                          agent=ctx.name)
        if restart:
            gate.start(t, depth, speed_std=p.initial_rate_std)
            self.accepted = 0
            nis = 0.0
        else:
            gate.update(t, depth)
        self.consecutive = 0
        self.accepted += 1
        age = max(0.0, ctx.now() - t)
        c_innov = math.exp(-nis / (2.0 * p.nis_scale))
        c_track = 1.0 - 0.5 ** self.accepted
        c_gate = 1.0 if self.last_rejection_t is None else 1.0 - math.exp(-(t - self.last_rejection_t) / p.recovery_s)
        c_age = 0.5 ** (age / p.age_half_life_s)
        confidence = min(1.0, max(0.0, c_innov * c_track * c_gate * c_age))
        ctx.represent("depth", {"depth": depth, "rate": gate.w}, confidence,
                      acquisition_context(ctx.reps, t, depth=depth))

    def _reject(self, t: float, depth: float, nis: float) -> None:
        self.rejected += 1
        self.last_rejection_t = t
        now = self.ctx.now()
        if now - self._last_rejection_event >= 1.0:
            self._last_rejection_event = now
            z_pred = self.gate.predict(t)[0]
            self.ctx.event("perception.rejected", f"{self.ctx.name}: rejected a depth of {depth:.3f} m against "
                           f"the predicted {z_pred:.3f} m ({math.sqrt(nis):.0f} sigma); {self.rejected} so far",
                           "info", agent=self.ctx.name, rejected=self.rejected)
