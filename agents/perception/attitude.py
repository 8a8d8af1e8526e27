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

from eaauvs import Agent, Params
from eaauvs import ImuSample, make_context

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


class AttitudeFromImu(Agent[AttitudeParams]):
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
        p = self.params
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
        if t <= last[0] or not (math.isfinite(rates[0]) and math.isfinite(rates[1]) and math.isfinite(rates[2])):
            if t > last[0]:  # singular: restart the comparison from here
                self.last = (t, att, rates)
                self.history.clear()
                self.history.append((t, att, (0.0, 0.0, 0.0)))
            return None
        dt = t - last[0]
        # element by element (what the tuple expressions over zip() computed, in the same order)
        _, (u0, u1, u2), (i0, i1, i2) = self.history[-1]
        (a0, a1, a2), (b0, b1, b2) = att, last[1]
        tau, rem = math.tau, math.remainder
        unwrapped = (u0 + rem(a0 - b0, tau), u1 + rem(a1 - b1, tau), u2 + rem(a2 - b2, tau))
        (r0, r1, r2), (l0, l1, l2) = rates, last[2]
        integral = (i0 + 0.5 * (r0 + l0) * dt, i1 + 0.5 * (r1 + l1) * dt, i2 + 0.5 * (r2 + l2) * dt)
        self.last = (t, att, rates)
        history = self.history
        history.append((t, unwrapped, integral))
        while len(history) > 2 and history[1][0] <= t - p.window:
            history.popleft()  # keep the newest entry at least one window old as the baseline
        t0, (w0, w1, w2), (g0, g1, g2) = history[0]
        span = t - t0
        d0 = (unwrapped[0] - w0) - (integral[0] - g0)
        d1 = (unwrapped[1] - w1) - (integral[1] - g1)
        d2 = (unwrapped[2] - w2) - (integral[2] - g2)
        mismatch = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2) / span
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
                           make_context(sample.t, attitude=(phi, theta, psi)))
