"""Depth hold: a PID from the best 'depth' representation to the heave actuator.

With anti-windup by clamping and a derivative on the measurement, so a step in
the target gives no derivative kick. Holds the last command when no valid
depth is fresh, and commands zero thrust in its safe state.
"""

from __future__ import annotations

from pydantic import Field, PositiveFloat

from eaauvs import ActuatorCommand, Agent, Params


class DepthHoldParams(Params):
    target: float = Field(5.0, ge=0.0, description="m")
    kp: float = Field(40.0, ge=0.0, description="N/m")
    ki: float = Field(2.0, ge=0.0, description="N/(m s)")
    kd: float = Field(60.0, ge=0.0, description="N s/m")
    limit: PositiveFloat = Field(40.0, description="N, heave thrust limit")
    max_age: PositiveFloat = Field(1.0, description="s; older depth is not used")


class DepthHold(Agent):
    """PID depth controller on the heave thruster."""

    Params = DepthHoldParams
    loop = "fast"

    async def setup(self) -> None:
        self.integral = 0.0
        self.last: tuple[float, float] | None = None
        self.command = 0.0

    def step(self) -> None:
        p: DepthHoldParams = self.params  # type: ignore[assignment]
        ctx = self.ctx
        rep = ctx.reps.best("depth", max_age=p.max_age)
        if rep is None:
            return
        depth = float(rep.value["depth"])  # type: ignore[arg-type]
        error = p.target - depth
        rate = 0.0
        if self.last is not None and rep.stamp > self.last[0]:
            rate = (depth - self.last[1]) / (rep.stamp - self.last[0])
        if self.last is None or rep.stamp > self.last[0]:
            self.last = (rep.stamp, depth)
        dt = ctx.period or 0.0
        unsat = p.kp * error + p.ki * self.integral - p.kd * rate
        if abs(unsat) < p.limit or (unsat > 0) != (error > 0):  # integrate only when it helps (anti-windup)
            self.integral += error * dt
        self.command = max(-p.limit, min(p.limit, p.kp * error + p.ki * self.integral - p.kd * rate))
        ctx.publish("actuator/heave", ActuatorCommand(t=ctx.now(), value=self.command, unit="N", source=ctx.name))

    def safe(self) -> None:
        self.ctx.publish("actuator/heave", ActuatorCommand(t=self.ctx.now(), value=0.0, unit="N", source=self.ctx.name))
