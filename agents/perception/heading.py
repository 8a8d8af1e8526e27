"""Heading from a compass sample, with confidence from the implied turn rate."""

from __future__ import annotations

import math

from pydantic import Field, PositiveFloat

from eaauvs import AcquisitionContext, Agent, Params, ScalarSample


class HeadingParams(Params):
    max_turn_rate: PositiveFloat = Field(1.0, description="rad/s; faster apparent turns lower confidence")


class HeadingFromCompass(Agent):
    """Turns compass samples into 'heading' representations (rad, NED, from north)."""

    Params = HeadingParams
    loop = "event"

    async def setup(self) -> None:
        self.sub = self.ctx.subscribe("sensor/compass", ScalarSample)

    async def run(self) -> None:
        p: HeadingParams = self.params  # type: ignore[assignment]
        last: tuple[float, float] | None = None
        async for _key, sample in self.sub:
            confidence = 1.0
            if last is not None and sample.t > last[0]:
                rate = abs(math.remainder(sample.value - last[1], math.tau)) / (sample.t - last[0])
                confidence = max(0.0, min(1.0, 1.5 - rate / p.max_turn_rate))
            last = (sample.t, sample.value)
            self.ctx.represent("heading", {"heading": sample.value}, confidence,
                               AcquisitionContext(stamp=sample.t, attitude=(0.0, 0.0, sample.value)))
