"""Attitude and body rates from the IMU, with confidence from the Euler-angle rate against the gyro.

Each IMU sample becomes an ``attitude`` representation whose value is
{phi, theta, psi} (rad, ZYX Euler angles, NED) and {p, q, r} (rad/s, body
rates as the gyro gives them).

The confidence is earned from kinematic consistency. The gyro's body rates
map to Euler-angle rates through the ZYX transformation T(Theta) (Fossen
2021, Section 2.2.1; ``Tzyx`` in PythonVehicleSimulator ``lib/gnc.py``)::

    phi_dot   = p + (q sin phi + r cos phi) tan theta
    theta_dot = q cos phi - r sin phi
    psi_dot   = (q sin phi + r cos phi) / cos theta

Integrated over the last ``window`` seconds (trapezoid), they predict how
far the Euler angles should have moved; the measured change (unwrapped)
is compared with that prediction. The mismatch, divided by the span, is a
rate (rad/s) whose norm ``m`` gives ``confidence = 1 / (1 + m / consistency)``.
Averaging over a window rather than differencing two samples keeps the
angle noise from swamping the test: 0.5 deg of heading noise differenced
over 10 ms looks like 1.2 rad/s, over 0.5 s like 0.025 rad/s. A stuck,
frozen or jumping attitude, or a gyro that disagrees with it, shows as a
mismatch. Near theta = +-90 deg the transformation is singular, so the
confidence also falls linearly from 1 at ``max_pitch_deg`` to 0 at 90 deg.

The first sample (nothing to compare with) and samples not newer than the
previous one are not published.
"""

from __future__ import annotations

import math
from collections import deque

from pydantic import Field, PositiveFloat

from eaauvs import AcquisitionContext, Agent, Params
from eaauvs.sensor_messages import ImuSample

__all__ = ["AttitudeFromImu", "AttitudeParams", "euler_rates"]

Vec3 = tuple[float, float, float]


class AttitudeParams(Params):
    window: PositiveFloat = Field(0.5, le=10.0, description="s; span over which angle changes are compared with "
                                  "the integrated gyro")
    consistency: PositiveFloat = Field(0.2, description="rad/s; the Euler-rate vs gyro mismatch that halves "
                                       "confidence")
    max_pitch_deg: float = Field(80.0, gt=0.0, lt=90.0, description="deg; beyond it the confidence falls to 0 "
                                 "at 90 deg (Euler singularity)")


def euler_rates(attitude: Vec3, rates: Vec3) -> Vec3:
    """(phi_dot, theta_dot, psi_dot) = T(phi, theta) (p, q, r), ZYX (Fossen's ``Tzyx``); singular at theta = +-90 deg."""
    phi, theta, _ = attitude
    p, q, r = rates
    s, c = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    lateral = q * s + r * c
    return (p + lateral * math.tan(theta), q * c - r * s, lateral / ct)


class AttitudeFromImu(Agent):
    """Turns IMU samples into 'attitude' representations {phi, theta, psi, p, q, r}."""

    Params = AttitudeParams
    loop = "event"

    async def setup(self) -> None:
        self.sub = self.ctx.handle("sensor/imu", ImuSample, self._on_imu)
        # (t, unwrapped Euler angles, integral of the gyro's Euler rates), oldest first
        self.history: deque[tuple[float, Vec3, Vec3]] = deque()
        self.last: tuple[float, Vec3, Vec3] | None = None  # t, raw angles, gyro Euler rates

    def _confidence(self, sample: ImuSample) -> float | None:
        """Append the sample to the history and return its confidence (None when it cannot be judged)."""
        p: AttitudeParams = self.params  # type: ignore[assignment]
        t, att = sample.t, sample.attitude
        if abs(att[1]) >= math.pi / 2.0:
            rates = (math.nan, math.nan, math.nan)
        else:
            rates = euler_rates(att, sample.angular_rate)
        last = self.last
        if last is None:
            self.last = (t, att, rates)
            self.history.append((t, att, (0.0, 0.0, 0.0)))
            return None
        if t <= last[0] or not all(math.isfinite(x) for x in rates):
            if t > last[0]:  # singular: restart the comparison from here
                self.last = (t, att, rates)
                self.history.clear()
                self.history.append((t, att, (0.0, 0.0, 0.0)))
            return None
        dt = t - last[0]
        _, unwrapped, integral = self.history[-1]
        unwrapped = tuple(u + math.remainder(a - b, math.tau) for u, a, b in zip(unwrapped, att, last[1]))
        integral = tuple(i + 0.5 * (a + b) * dt for i, a, b in zip(integral, rates, last[2]))
        self.last = (t, att, rates)
        self.history.append((t, unwrapped, integral))  # type: ignore[arg-type]
        while len(self.history) > 2 and self.history[1][0] <= t - p.window:
            self.history.popleft()  # keep the newest entry at least one window old as the baseline
        t0, a0, g0 = self.history[0]
        span = t - t0
        mismatch = math.sqrt(sum(((a - b) - (g - h)) ** 2 for a, b, g, h in zip(unwrapped, a0, integral, g0))) / span
        pitch_deg = math.degrees(abs(att[1]))
        singular = min(1.0, max(0.0, (90.0 - pitch_deg) / (90.0 - p.max_pitch_deg)))
        return singular / (1.0 + mismatch / p.consistency)

    async def run(self) -> None:
        await self.ctx.serve()

    def _on_imu(self, sample: ImuSample) -> None:
        confidence = self._confidence(sample)
        if confidence is None:
            return
        phi, theta, psi = sample.attitude
        p_rate, q_rate, r_rate = sample.angular_rate
        self.ctx.represent("attitude", {"phi": phi, "theta": theta, "psi": psi,
                                        "p": p_rate, "q": q_rate, "r": r_rate}, confidence,
                           AcquisitionContext(stamp=sample.t, attitude=(phi, theta, psi)))
