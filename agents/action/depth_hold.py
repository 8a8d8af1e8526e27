"""Depth hold: a PID from the best 'depth' representation to the heave demand (N, positive down).

The PID (:class:`eaauvs.control.PID`) has its derivative on the measurement,
filtered, conditional-integration anti-windup and output saturation. It
updates when a new depth representation arrives (dt from the stamps); with no
valid and fresh depth it holds its last command. Its safe state is zero
thrust.
"""

from __future__ import annotations

from pydantic import Field, PositiveFloat

from eaauvs import ActuatorCommand, Agent, Params
from eaauvs.control import PID, PIDGains


class DepthHoldParams(Params):
    target: float = Field(5.0, ge=0.0, description="m")
    kp: float = Field(10.0, ge=0.0, description="N/m")
    ki: float = Field(0.1, ge=0.0, description="N/(m s)")
    kd: float = Field(15.0, ge=0.0, description="N s/m")
    derivative_tau: float = Field(0.3, ge=0.0, description="s, derivative filter")
    limit: PositiveFloat = Field(9.0, description="N, heave demand limit")
    max_age: PositiveFloat = Field(1.0, description="s; older depth is not used")


class DepthHold(Agent):
    """PID depth controller on the heave demand."""

    Params = DepthHoldParams
    loop = "fast"

    async def setup(self) -> None:
        p: DepthHoldParams = self.params  # type: ignore[assignment]
        self.pid = PID(PIDGains(kp=p.kp, ki=p.ki, kd=p.kd, derivative_tau=p.derivative_tau,
                                out_min=-p.limit, out_max=p.limit))
        self.last_stamp: float | None = None

    def step(self) -> None:
        p: DepthHoldParams = self.params  # type: ignore[assignment]
        ctx = self.ctx
        rep = ctx.reps.best("depth", max_age=p.max_age)
        if rep is not None and (self.last_stamp is None or rep.stamp > self.last_stamp):
            dt = rep.stamp - self.last_stamp if self.last_stamp is not None else (ctx.period or 0.02)
            self.last_stamp = rep.stamp
            self.pid.update(p.target, float(rep.value["depth"]), dt)  # type: ignore[arg-type]
        if rep is not None:
            ctx.publish("actuator/heave", ActuatorCommand(t=ctx.now(), value=self.pid.output, unit="N",
                                                          source=ctx.name))

    def safe(self) -> None:
        self.ctx.publish("actuator/heave", ActuatorCommand(t=self.ctx.now(), value=0.0, unit="N", source=self.ctx.name))
