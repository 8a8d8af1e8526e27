"""Heading hold at constant surge thrust: a PD from the best 'heading' to the yaw moment."""

from __future__ import annotations

import math

from pydantic import Field, PositiveFloat

from eaauvs import ActuatorCommand, Agent, Params


class HeadingHoldParams(Params):
    heading_deg: float = Field(0.0, ge=-360.0, le=360.0, description="deg from north")
    thrust: float = Field(10.0, ge=0.0, description="N, constant surge thrust")
    kp: float = Field(4.0, ge=0.0, description="N m/rad")
    kd: float = Field(6.0, ge=0.0, description="N m s/rad")
    limit: PositiveFloat = Field(5.0, description="N m, yaw moment limit")
    max_age: PositiveFloat = Field(1.0, description="s; older heading is not used")


class HeadingHold(Agent):
    """PD heading controller on the yaw moment, with constant surge thrust."""

    Params = HeadingHoldParams
    loop = "fast"

    async def setup(self) -> None:
        self.last: tuple[float, float] | None = None

    def step(self) -> None:
        p: HeadingHoldParams = self.params  # type: ignore[assignment]
        ctx = self.ctx
        now = ctx.now()
        ctx.publish("actuator/thrust", ActuatorCommand(t=now, value=p.thrust, unit="N", source=ctx.name))
        rep = ctx.reps.best("heading", max_age=p.max_age)
        if rep is None:
            return
        heading = float(rep.value["heading"])  # type: ignore[arg-type]
        error = math.remainder(math.radians(p.heading_deg) - heading, math.tau)
        rate = 0.0
        if self.last is not None and rep.stamp > self.last[0]:
            rate = math.remainder(heading - self.last[1], math.tau) / (rep.stamp - self.last[0])
        if self.last is None or rep.stamp > self.last[0]:
            self.last = (rep.stamp, heading)
        moment = max(-p.limit, min(p.limit, p.kp * error - p.kd * rate))
        ctx.publish("actuator/yaw", ActuatorCommand(t=now, value=moment, unit="N m", source=ctx.name))

    def safe(self) -> None:
        now = self.ctx.now()
        for name in ("thrust", "yaw"):
            self.ctx.publish(f"actuator/{name}", ActuatorCommand(t=now, value=0.0, source=self.ctx.name))
