"""Wheel odometry of a two-wheeled hull crawler, with confidence from wheel-speed consistency.

From accumulated encoder ticks (``counts_per_rev`` a turn) and the drive's
reported wheel speeds omega (rad/s), with wheel radius r and track W (the
Searazor's ``wheel_radius`` and ``width``):

    distance  += r (d_left + d_right) / 2,   d = 2 pi (ticks - ticks_prev) / counts_per_rev
    v_side     = r omega_side                     (the reported speeds: left_speed, right_speed)
    speed      = (v_left + v_right) / 2
    yaw_rate   = (v_left - v_right) / W           (body z into the hull: a faster left wheel turns
                                                   the crawler to starboard, positive r)

Value: {distance (m, signed along body x), speed (m/s), yaw_rate (rad/s),
left_speed, right_speed (m/s)}. The first sample sets the tick baseline and
is not published (nothing to compare yet).

The confidence is earned from wheel-speed consistency (see the class).
"""

from __future__ import annotations

import math
from typing import ClassVar

from pydantic import Field, PositiveFloat

from eaauvs import EncoderSample, PerceptionAgent, PerceptionParams, acquisition_context


__all__ = ["WheelOdometry", "OdometryParams"]

QUANTISATION_VARIANCE = 1.0 / 6.0  # ticks^2: the difference of two independent uniform roundings
NIS_CLIP = 100.0  # a single sample enters the average at most this large


class OdometryParams(PerceptionParams):
    wheel_radius: PositiveFloat = Field(0.048, description="m (the Searazor's wheel_radius)")
    width: PositiveFloat = Field(0.30, description="m, W, track between the wheel mid-planes (the Searazor's width)")
    speed_noise_rad_s: PositiveFloat = Field(0.01, description="rad/s (1 sigma) of the reported wheel speeds")
    gyro_sigma: PositiveFloat = Field(0.006, description="rad/s (1 sigma) of the attitude's yaw rate r")
    max_accel: PositiveFloat = Field(3.0, description="m/s^2; the wheel acceleration that traction can "
                                     "plausibly give the crawler")
    max_wheel_speed: PositiveFloat = Field(100.0, description="rad/s; beyond it a sample is impossible")
    window_s: PositiveFloat = Field(0.5, description="s; the averaging time of the NIS")
    max_age: PositiveFloat = Field(0.05, description="s; an attitude older than this is not compared")


class WheelOdometry(PerceptionAgent[OdometryParams]):
    """Turns wheel-encoder samples into 'odometry' {distance, speed, yaw_rate, left_speed, right_speed}.

    Confidence. Commanded against measured speed is not available here, so the
    evidence is the agreement of what the encoders say two ways, and physics:

    - each wheel's tick-derived mean speed over the interval, r d / dt, against
      the mean of its reported speeds at both ends (the trapezoid cancels a
      steady acceleration); the expected difference has variance
      s_q^2 + s_w^2 / 2, s_q = (2 pi r / N) / (dt sqrt 6) (the difference of two
      uniform quantisations), s_w = r ``speed_noise_rad_s``;
    - when a fresh ``attitude`` representation gives the gyro's r: the wheels'
      yaw rate against it, variance s_w^2 2 / W^2 + ``gyro_sigma``^2 (a wheel
      that slips or spins alone turns the crawler less than its speed says);
    - NIS = sum of the squared normalised differences (m = 2 or 3 dof),
      averaged over ``window_s`` as NISbar:
      c_slip = exp(-max(0, NISbar - m) / (2 m));
    - acceleration plausibility, a = the larger wheel's |dv/dt| from the
      reported speeds: c_accel = exp(-(a / ``max_accel``)^2 / 2) (a wheel
      spinning up faster than traction can accelerate the crawler is slipping).

    confidence = c_slip c_accel.
    """

    Params = OdometryParams
    kinds = ("odometry",)
    sensor = "encoders"
    sample_model = EncoderSample
    cost_s: ClassVar[float] = 4e-5  # measured in a mission, publishing included: 35-45 us a sample

    async def prepare(self) -> None:
        self.prev: EncoderSample | None = None
        self.distance = 0.0
        self.nis_mean: float | None = None

    def _speed_checks(self, s: EncoderSample) -> list[tuple[str, float | None, float, float]]:
        top = self.params.max_wheel_speed
        return [("left_speed", s.left_speed, -top, top), ("right_speed", s.right_speed, -top, top)]

    def on_sample(self, s: EncoderSample) -> None:
        p = self.params
        ctx = self.ctx
        prev = self.prev
        if prev is not None and s.t <= prev.t:
            return
        if prev is None or s.counts_per_rev != prev.counts_per_rev:
            if self.admit(self._speed_checks(s)):
                self.prev = s  # the baseline
            return
        speeds = self._speed_checks(s)
        dt = s.t - prev.t
        r, n = p.wheel_radius, s.counts_per_rev
        tick_m = 2.0 * math.pi * r / n
        d_left = (s.left_ticks - prev.left_ticks) * tick_m
        d_right = (s.right_ticks - prev.right_ticks) * tick_m
        if not self.admit(speeds + [("left tick rate", d_left / (r * dt), -p.max_wheel_speed, p.max_wheel_speed),
                                    ("right tick rate", d_right / (r * dt), -p.max_wheel_speed,
                                     p.max_wheel_speed)]):
            return  # keep the baseline: a counter jump or an impossible speed is not the wheels' motion
        self.prev = s
        self.distance += 0.5 * (d_left + d_right)
        v_left, v_right = r * s.left_speed, r * s.right_speed
        mean_left, mean_right = 0.5 * r * (s.left_speed + prev.left_speed), 0.5 * r * (s.right_speed + prev.right_speed)
        s_w = r * p.speed_noise_rad_s
        var_wheel = QUANTISATION_VARIANCE * (tick_m / dt) ** 2 + 0.5 * s_w * s_w
        nis = ((d_left / dt - mean_left) ** 2 + (d_right / dt - mean_right) ** 2) / var_wheel
        m = 2
        yaw_rate = (v_left - v_right) / p.width
        att = ctx.reps.best("attitude", max_age=p.max_age)
        if att is not None:
            var_yaw = 2.0 * s_w * s_w / (p.width * p.width) + p.gyro_sigma * p.gyro_sigma
            nis += (yaw_rate - float(att.value["r"])) ** 2 / var_yaw  # type: ignore[arg-type]
            m = 3
        nis = min(nis, NIS_CLIP)
        if self.nis_mean is None:
            self.nis_mean = float(m)
        self.nis_mean += min(1.0, dt / p.window_s) * (nis - self.nis_mean)
        c_slip = math.exp(-max(0.0, self.nis_mean - m) / (2.0 * m))
        accel = max(abs(v_left - r * prev.left_speed), abs(v_right - r * prev.right_speed)) / dt
        c_accel = math.exp(-0.5 * (accel / p.max_accel) ** 2)
        ctx.represent("odometry", {"distance": self.distance, "speed": 0.5 * (v_left + v_right),
                                   "yaw_rate": yaw_rate, "left_speed": v_left, "right_speed": v_right},
                      c_slip * c_accel, acquisition_context(ctx.reps, s.t))
