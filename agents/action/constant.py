"""Constant actuator commands, optionally in timed steps: the open-loop driver for plant checks.

Like the fixed-command runs of Fossen's simulator: ``commands`` are held from
the start; ``steps`` change some of them at given times.
"""

from __future__ import annotations

import math

from pydantic import Field, field_validator

from eaauvs import ActuatorCommand, Agent, Params


class CommandStep(Params):
    at: float = Field(ge=0.0, description="s")
    commands: dict[str, float]


class ConstantParams(Params):
    commands: dict[str, float] = Field(default_factory=dict, description="actuator name -> value, in its unit")
    steps: list[CommandStep] = Field(default_factory=list)

    @field_validator("commands")
    @classmethod
    def _finite(cls, v: dict[str, float]) -> dict[str, float]:
        for name, value in v.items():
            if not math.isfinite(value):
                raise ValueError(f"{name}: a command must be a finite number")
        return v


class ConstantCommands(Agent):
    """Publishes fixed actuator commands (and timed changes) on the fast loop."""

    Params = ConstantParams
    loop = "fast"

    async def setup(self) -> None:
        self.current = dict(self.params.commands)  # type: ignore[attr-defined]
        self.pending = sorted(self.params.steps, key=lambda s: s.at)  # type: ignore[attr-defined]

    def step(self) -> None:
        ctx = self.ctx
        now = ctx.now()
        while self.pending and self.pending[0].at <= now + 1e-9:
            self.current.update(self.pending.pop(0).commands)
        for name, value in self.current.items():
            ctx.publish(f"actuator/{name}", ActuatorCommand(t=now, value=value, source=ctx.name))

    def safe(self) -> None:
        now = self.ctx.now()
        for name in self.current:
            self.ctx.publish(f"actuator/{name}", ActuatorCommand(t=now, value=0.0, source=self.ctx.name))
