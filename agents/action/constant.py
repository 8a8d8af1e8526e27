"""Constant actuator commands, optionally in timed steps: the open-loop driver for plant checks.

Like the fixed-command runs of Fossen's simulator: ``commands`` are held from
the start; ``steps`` change some of them at given mission times.

**The safety envelope.** This is an :class:`~eaauvs._action.ActionAgent`
without setpoints: it tracks nothing, so it cannot follow the envelope's
override (a held depth, a heading, a surfacing). What an engineer running an
open-loop test under a ``safety`` section expects is that the envelope
takes the vehicle out of the test's hands, so:

- at ``hold`` and ``surface`` it yields: every actuator it drives goes to
  its safe state (0) and stays there while the envelope is at either level,
  with an ``action.yielded`` warning event when it yields and an
  ``action.resumed`` event when the envelope is back at ``nominal`` or
  ``warn`` (after an operator's acknowledgement) and the commands resume;
- at ``all_stop`` the base commands the safe state, as for every action agent.

Yielding stops the drive; it does not bring the vehicle up. A positively
buoyant vehicle then rises by itself, a neutral one stays near where it
was. A mission that needs the envelope to hold a depth or surface the
vehicle drives it with closed-loop agents (``depth-hold``, the autopilots,
``remus-speed-autopilot`` for a REMUS's propeller). Timed ``steps`` keep to
the mission clock while the agent has yielded, so on resuming it commands
what the script says for that time.

The other choice, refusing a ``safety`` section beside this agent at load,
would take the envelope away from the open-loop runs where a depth limit or
a leak is most worth watching; yielding keeps it, and the load-time check
stays for agents that cannot obey at all.
"""

from __future__ import annotations

import math

from pydantic import Field, field_validator

from eaauvs import Params
from eaauvs import ActionAgent, ActionParams, SetpointRange
from eaauvs.preflight import Command


def _finite(v: dict[str, float]) -> dict[str, float]:
    for name, value in v.items():
        if not math.isfinite(value):
            raise ValueError(f"{name}: a command must be a finite number")
    return v


class CommandStep(Params):
    at: float = Field(ge=0.0, description="s")
    commands: dict[str, float]

    @field_validator("commands")
    @classmethod
    def _finite(cls, v: dict[str, float]) -> dict[str, float]:
        return _finite(v)


class ConstantParams(ActionParams):
    commands: dict[str, float] = Field(default_factory=dict, description="actuator name -> value, in its unit")
    steps: list[CommandStep] = Field(default_factory=list)

    @field_validator("commands")
    @classmethod
    def _finite(cls, v: dict[str, float]) -> dict[str, float]:
        return _finite(v)


class ConstantCommands(ActionAgent[ConstantParams]):
    """Publishes fixed actuator commands (and timed changes) on the fast loop; yields to the safety envelope."""

    Params = ConstantParams

    @classmethod
    def preflight_targets(cls, params: ConstantParams) -> list[Command]:
        out = [Command(("commands", name), name, value) for name, value in params.commands.items()]
        for i, step in enumerate(params.steps):
            out += [Command(("steps", i, "commands", name), name, value) for name, value in step.commands.items()]
        return out

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        return {}

    async def prepare(self) -> None:
        p = self.params
        self.current = dict(p.commands)
        self.pending = sorted(p.steps, key=lambda s: s.at)
        names = dict.fromkeys(p.commands)
        for step in p.steps:
            names.update(dict.fromkeys(step.commands))
        self.actuators = {name: 0.0 for name in names}  # the safe state: every actuator it ever drives at 0
        self.yielded_at: float | None = None

    def control(self, now: float, dt: float) -> dict[str, float]:
        while self.pending and self.pending[0].at <= now + 1e-9:
            self.current.update(self.pending.pop(0).commands)
        state = self.setpoints.safety
        if self.setpoints.overriding:
            assert state is not None
            if self.yielded_at is None:
                self.yielded_at = now
                self.ctx.event("action.yielded", f"{self.ctx.name}: the safety envelope is at {state.level}; fixed "
                               f"commands cannot follow its override, so {', '.join(self.actuators)} go to their "
                               f"safe state", "warning", level=state.level)
            return dict(self.actuators)
        if self.yielded_at is not None:
            level = state.level if state is not None else "nominal"
            self.ctx.event("action.resumed", f"{self.ctx.name}: the safety envelope is at {level} after "
                           f"{now - self.yielded_at:.1f} s; the fixed commands resume", "info", level=level)
            self.yielded_at = None
        return dict(self.current)
