"""Heading from the IMU's attitude, with confidence from the implied turn rate against the gyro."""

from __future__ import annotations

import math

from pydantic import Field, PositiveFloat

from eaauvs import Agent, Params
from eaauvs import ImuSample, make_context


class HeadingParams(Params):
    max_turn_rate: PositiveFloat = Field(1.0, description="rad/s; faster apparent turns lower confidence")
    consistency: PositiveFloat = Field(0.2, description="rad/s; heading rate vs gyro r mismatch that halves confidence")


class HeadingFromImu(Agent[HeadingParams]):
    """Turns IMU attitude into 'heading' representations (rad, NED, from north)."""

    Params = HeadingParams
    loop = "event"

    async def setup(self) -> None:
        self.sub = self.ctx.handle("sensor/imu", ImuSample, self._on_imu)
        self.last: tuple[float, float] | None = None  # (t, psi) of the previous sample

    async def run(self) -> None:
        await self.ctx.serve()

    def _on_imu(self, sample: ImuSample) -> None:
        p = self.params
        last = self.last
        phi, theta, psi = sample.attitude
        confidence = 1.0
        if last is not None and sample.t > last[0]:
            rate = math.remainder(psi - last[1], math.tau) / (sample.t - last[0])
            mismatch = abs(rate - sample.angular_rate[2])
            confidence = max(0.0, min(1.0, 1.5 - abs(rate) / p.max_turn_rate)) / (1.0 + mismatch / p.consistency)
        self.last = (sample.t, psi)
        self.ctx.represent("heading", {"heading": psi}, confidence,
                           make_context(sample.t, attitude=(phi, theta, psi)))
