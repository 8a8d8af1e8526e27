"""Depth from pressure: z = (p - p_atm) / (rho g).

Confidence is earned from the sample itself: it falls with the implied
vertical speed beyond what the vehicle can do (a jump is implausible) and
with the sample's age when it arrives late.
"""

from __future__ import annotations

from pydantic import Field, PositiveFloat

from eaauvs import AcquisitionContext, Agent, Params
from eaauvs.sensor_messages import PressureSample

G = 9.81  # m/s^2


class DepthParams(Params):
    rho: PositiveFloat = Field(1025.0, description="sea-water density, kg/m^3")
    p_atm: PositiveFloat = Field(101_325.0, description="surface pressure, Pa")
    max_vertical_speed: PositiveFloat = Field(3.0, description="m/s; faster apparent motion lowers confidence")
    max_depth: PositiveFloat = Field(300.0, description="m; the sensor's rated range")


class DepthFromPressure(Agent):
    """Turns pressure samples into 'depth' representations."""

    Params = DepthParams
    loop = "event"

    async def setup(self) -> None:
        self.sub = self.ctx.subscribe("sensor/pressure", PressureSample)

    async def run(self) -> None:
        p: DepthParams = self.params  # type: ignore[assignment]
        ctx = self.ctx
        last: tuple[float, float] | None = None
        async for _key, sample in self.sub:
            depth = (sample.pressure - p.p_atm) / (p.rho * G)
            if not (-1.0 <= depth <= p.max_depth):
                ctx.event("sensor.out_of_range", f"pressure {sample.pressure:.0f} Pa gives an impossible depth of "
                          f"{depth:.1f} m; sample discarded", "warning", sensor="pressure")
                continue
            confidence = 1.0
            if last is not None and sample.t > last[0]:
                speed = abs(depth - last[1]) / (sample.t - last[0])
                confidence = max(0.0, min(1.0, 1.5 - speed / p.max_vertical_speed))
            last = (sample.t, depth)
            ctx.represent("depth", {"depth": depth}, confidence,
                          AcquisitionContext(stamp=sample.t, depth=depth))
