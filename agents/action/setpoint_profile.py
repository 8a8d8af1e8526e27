"""Setpoints from the mission file: constants, timed steps and piecewise-linear ramps (a scripted profile).

Like MOOS-IvP's scripted setpoints (``uTimerScript``), for missions whose
reference is known in advance, such as the Searazor paper's "predefined
ramp profile". Each variable (``setpoint/<variable>``, SI units, see
:class:`eaauvs._messages.Setpoint`) has one of:

- a number: published from the start, unchanged;
- ``steps: [[t, value], ...]``: ``value`` from time ``t`` (s) until the next step;
- ``points: [[t, value], ...]``: linear between the points, held after the last.

Before its first time a variable is not published (its action agent has no
setpoint yet and keeps its safe output); after ``end`` (s), if given, it is
no longer published, and its setpoint then ages out at the action agent.
Published on the fast loop, with ``behaviour`` set to the agent's name.
"""

from __future__ import annotations

import bisect
import math

from pydantic import Field, model_validator

from eaauvs import Agent, Params
from eaauvs import Setpoint
from eaauvs.preflight import SetpointValue

__all__ = ["SetpointProfile", "ProfileParams", "VariableProfile"]


class VariableProfile(Params):
    steps: list[tuple[float, float]] | None = Field(None, description="[[t (s), value], ...]: held from each t")
    points: list[tuple[float, float]] | None = Field(None, description="[[t (s), value], ...]: linear between")
    end: float | None = Field(None, gt=0.0, description="s; not published after this time")

    @model_validator(mode="after")
    def _check(self) -> "VariableProfile":
        if (self.steps is None) == (self.points is None):
            raise ValueError("give exactly one of 'steps' or 'points'")
        table = self.steps if self.steps is not None else self.points
        assert table is not None
        if not table:
            raise ValueError("a profile needs at least one [t, value] pair")
        for t, v in table:
            if not (math.isfinite(t) and math.isfinite(v)) or t < 0.0:
                raise ValueError(f"[{t}, {v}]: times must be finite and >= 0 s, values finite")
        times = [t for t, _ in table]
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f"times must increase strictly, got {times}")
        if self.end is not None and self.end <= times[0]:
            raise ValueError(f"'end' ({self.end} s) must come after the first time ({times[0]} s)")
        return self

    def value_at(self, t: float) -> float | None:
        """The setpoint at time ``t`` (s), or None when nothing is to be published."""
        table = self.steps if self.steps is not None else self.points
        assert table is not None
        if t + 1e-9 < table[0][0] or (self.end is not None and t > self.end + 1e-9):
            return None
        times = [p[0] for p in table]
        i = bisect.bisect_right(times, t + 1e-9) - 1
        if self.steps is not None or i >= len(table) - 1:
            return table[i][1]
        (t0, v0), (t1, v1) = table[i], table[i + 1]
        return v0 + (v1 - v0) * (t - t0) / (t1 - t0)


class ProfileParams(Params):
    profile: dict[str, float | VariableProfile] = Field(
        default_factory=dict, description="setpoint variable -> a constant, or {steps | points, end}")

    @model_validator(mode="after")
    def _finite(self) -> "ProfileParams":
        for name, spec in self.profile.items():
            if not name or "/" in name or "*" in name:
                raise ValueError(f"{name!r} is not a setpoint variable name")
            if isinstance(spec, float) and not math.isfinite(spec):
                raise ValueError(f"{name}: a constant setpoint must be a finite number")
        return self


class SetpointProfile(Agent[ProfileParams]):
    """Publishes the mission's scripted setpoints on the fast loop."""

    Params = ProfileParams
    loop = "fast"

    @classmethod
    def preflight_targets(cls, params: ProfileParams) -> list[SetpointValue]:
        out = []
        for name, spec in params.profile.items():
            if isinstance(spec, (int, float)):
                out.append(SetpointValue(("profile", name), name, float(spec)))
                continue
            table, key = (spec.steps, "steps") if spec.steps is not None else (spec.points, "points")
            out += [SetpointValue(("profile", name, key, k, 1), name, float(v)) for k, (_t, v) in enumerate(table or [])]
        return out

    async def setup(self) -> None:
        self.profile: dict[str, float | VariableProfile] = dict(self.params.profile)

    def values(self, t: float) -> dict[str, float]:
        out: dict[str, float] = {}
        for name, spec in self.profile.items():
            value = float(spec) if isinstance(spec, (int, float)) else spec.value_at(t)
            if value is not None:
                out[name] = value
        return out

    def step(self) -> None:
        ctx = self.ctx
        now = ctx.now()
        for name, value in self.values(now).items():
            ctx.publish(f"setpoint/{name}", Setpoint(t=now, variable=name, value=value, source=ctx.name,
                                                     behaviour=ctx.name))
