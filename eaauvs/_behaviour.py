"""Sensorimotor behaviours: the plug-ins the decision agent chooses among (``eaauvs.behaviours``).

Seed 001, section 4: the decision agent chooses "the sensor-motor behavior
to be activated or inhibited depending on the target, performances and
events", and "each behavior also assigns a weight to each representation in
terms of its direct use, and this weight is combined with the intrinsic
evaluation of the data representation". A behaviour here declares:

- ``uses``: the representation kinds it uses, each with a weight. Its score
  is ``sum(weight x confidence x validity)`` over them, from the freshest
  valid representation of each kind (validity 0 when there is none, or it is
  older than ``max_age``);
- ``proposes``: the setpoint variables its control law may set
  (:class:`~eaauvs._messages.Setpoint`). A behaviour never writes an actuator:
  the action agents do;
- :meth:`Behaviour.propose`, the control law: ``{variable: value}``;
- :meth:`Behaviour.predict`, its prediction of the next perception from the
  previous one and its current command, for the diagnostic agent's
  internal-coupling check (:class:`~eaauvs._messages.Prediction`);
- :meth:`Behaviour.status`, its completion and failure conditions.

A behaviour is plain, synchronous code run by the decision agent on the slow
loop, so a third-party behaviour needs no knowledge of the bus.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal

from pydantic import BaseModel, JsonValue

from ._agent import NoParams
from ._messages import Representation

if TYPE_CHECKING:
    from ._agent import AgentContext

__all__ = ["Behaviour", "BehaviourContext", "Status", "PredictionSpec", "RUNNING", "Dwell"]


@dataclass(frozen=True)
class Status:
    state: Literal["running", "completed", "failed"]
    reason: str = ""


RUNNING = Status("running")


@dataclass(frozen=True)
class PredictionSpec:
    """``field`` of representation ``kind`` is expected to read ``value`` at ``t_for``, within ``tolerance``."""

    kind: str
    field: str
    value: float
    t_for: float
    tolerance: float


class Dwell:
    """How long a condition has held without a break (s): the "for N s within tolerance" of completions."""

    def __init__(self) -> None:
        self.since: float | None = None

    def held(self, now: float, holds: bool) -> float:
        if not holds:
            self.since = None
            return 0.0
        if self.since is None:
            self.since = now
        return now - self.since


class BehaviourContext:
    """What a behaviour sees: the representations, the time, and its task's start."""

    def __init__(self, agent_ctx: "AgentContext", name: str, task: str, max_age: float,
                 shared: dict[str, Any] | None = None) -> None:
        self._ctx = agent_ctx
        #: one dict per running task, shared by its behaviours (what one learns, its alternative can use)
        self.shared: dict[str, Any] = shared if shared is not None else {}
        self.name = name
        self.task = task
        self.max_age = max_age
        self.started = agent_ctx.now()
        self.log = agent_ctx.log.getChild(name)

    def now(self) -> float:
        return self._ctx.now()

    @property
    def elapsed(self) -> float:
        return self._ctx.now() - self.started

    def best(self, kind: str, max_age: float | None = None) -> Representation | None:
        """The valid representation of ``kind`` with the highest confidence, no older than ``max_age``."""
        return self._ctx.reps.best(kind, max_age=self.max_age if max_age is None else max_age)

    def value(self, kind: str, field: str, max_age: float | None = None) -> float | None:
        """A numeric field of the best representation of ``kind``, or None."""
        rep = self.best(kind, max_age)
        if rep is None:
            return None
        v = rep.value.get(field)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None

    def event(self, kind: str, text: str, severity: str = "info", **data: JsonValue) -> None:
        self._ctx.event(kind, f"{self.name}: {text}", severity, behaviour=self.name, **data)  # type: ignore[arg-type]


class Behaviour:
    """Subclass this to write a behaviour; register it under the ``eaauvs.behaviours`` entry point."""

    Params: ClassVar[type[BaseModel]] = NoParams
    uses: ClassVar[dict[str, float]] = {}
    proposes: ClassVar[tuple[str, ...]] = ()
    description: ClassVar[str] = ""
    #: the score below which it is not eligible; None: half the sum of its weights (a mission may override)
    min_score: ClassVar[float | None] = None

    def __init__(self, ctx: BehaviourContext, params: Any) -> None:
        self.ctx = ctx
        self.params = params

    @classmethod
    def chart(cls, params: Any) -> list[tuple[float, float]]:
        """The [north, east] points (m) this behaviour will go to, in order, known from its parameters alone:
        what an operator's plan view draws for it before it runs. None by default."""
        return []

    def start(self) -> None:
        """Called when the behaviour is first activated in its task."""

    def resume(self) -> None:
        """Called when it is activated again after an inhibition in the same task: its progress (the next
        waypoint, a captured station, a turn's target) is kept; override to refresh what must be."""

    def propose(self) -> dict[str, float]:
        """The control law: setpoints for some of ``proposes``; an empty dict proposes nothing this tick."""
        return {}

    def predict(self, horizon: float) -> list[PredictionSpec]:
        """What the next perception should be ``horizon`` s from now, given the current command."""
        return []

    def status(self) -> Status:
        """Completion and failure conditions; ``RUNNING`` until one holds."""
        return RUNNING

    @property
    def can_complete(self) -> bool:
        """Whether :meth:`status` can ever say completed (a hold behaviour cannot)."""
        return type(self).status is not Behaviour.status
