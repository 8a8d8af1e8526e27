"""The agent base and the context an agent gets.

An agent is an asyncio task with a small lifecycle: ``setup``, then either a
periodic ``step`` (on the fast loop, the slow loop, or its own rate) or an
event-driven ``run``, then ``teardown``. Its parameters are a pydantic model
with ``extra="forbid"``. It sees the world only through its
:class:`AgentContext`: the bus, the representation database, the clock, a
logger and a seeded random generator. Agents never hold references to each
other.
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Awaitable, Callable, ClassVar, Generic, Literal, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, JsonValue

from ._clock import Clock
from ._keys import check_name
from ._mailbox import Mailbox
from ._messages import (AcquisitionContext, Event, Message, Representation, Severity, make_context,
                       make_representation)

if TYPE_CHECKING:
    from ._bus import Bus, Subscription
    from ._representations import RepresentationDB

__all__ = ["Agent", "AgentContext", "AgentStats", "NoParams", "Params", "Vehicle", "LoopName", "Overrun"]

LoopName = Literal["fast", "slow", "event"]
Overrun = Literal["skip", "catch_up"]
M = TypeVar("M", bound=Message)
P = TypeVar("P", bound=BaseModel)


class Params(BaseModel):
    """Base for agent and vehicle parameters: frozen, unknown keys refused."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class NoParams(Params):
    """For agents that take no parameters."""


@dataclass
class AgentStats:
    state: str = "starting"
    steps: int = 0
    deadline_misses: int = 0
    restarts: int = 0
    last_step_t: float | None = None
    step_wall_total_s: float = 0.0
    error: str = ""
    stalls: int = 0  # times the watchdog found it stalled (eaauvs._watchdog)


class AgentContext:
    """Everything an agent may touch. Keys are relative to ``eaauvs/<vehicle>/``."""

    def __init__(
        self,
        *,
        name: str,
        type_name: str,
        vehicle_root: str,
        bus: "Bus",
        reps: "RepresentationDB",
        clock: Clock,
        rng: np.random.Generator,
        period: float | None,
        stats: AgentStats,
    ) -> None:
        self.name = check_name(name, "agent name")
        self.type = type_name
        self.root = vehicle_root
        self.vehicle = vehicle_root.rsplit("/", 1)[-1]
        self.bus = bus
        self.reps = reps
        self.clock = clock
        self.rng = rng
        self.period = period
        self.stats = stats
        self.log = logging.getLogger(f"eaauvs.agent.{name}")
        self._subs: list["Subscription[Any]"] = []
        self._handled: list[tuple["Subscription[Any]", Callable[[Any], None]]] = []
        self._failures: Mailbox[BaseException] | None = None  # a handler's exception, for serve() to raise
        self._seq = 0
        self.registry: Any = None  # the runtime's plug-in registry (the decision agent builds behaviours from it)
        #: survives the agent's restarts (the context is the slot's, not the instance's): what a restarted
        #: agent must not forget, e.g. the safety envelope's latched responses
        self.stash: dict[str, Any] = {}

    def key(self, suffix: str) -> str:
        return f"{self.root}/{suffix}"

    def now(self) -> float:
        return self.clock.now()

    def publish(self, suffix: str, msg: Message) -> None:
        self.bus.publish(f"{self.root}/{suffix}", msg)

    def subscribe(self, suffix: str, model: type[M], **options: Any) -> "Subscription[M]":
        """Subscribe to ``eaauvs/<vehicle>/<suffix>``; closed for you when the agent stops."""
        sub = self.bus.subscribe(f"{self.root}/{suffix}", model, owner=self.name, **options)
        self._subs.append(sub)
        return sub

    def handle(self, suffix: str, model: type[M], handler: Callable[[M], None], **options: Any) -> "Subscription[M]":
        """Call ``handler(message)`` for each ``model`` message on ``suffix``, as this agent's work.

        An agent that handles its messages this way runs :meth:`serve` (``PerceptionAgent`` does). On the
        simulated clock the bus calls the handler within the publisher's call, at the same instant and in
        the same order as a mailbox would deliver it, but without waking a task per message; on the wall
        clock the agent's own task calls it from the subscription's mailbox, so its cost stays its own and a
        slow handler drops the oldest samples rather than delaying the publisher. Either way, an exception
        in the handler ends :meth:`serve` with it, as if raised from ``run()``: the runtime's crash policy
        applies, and nothing more is handled until the agent restarts.
        """
        if not self.clock.simulated:
            sub = self.subscribe(suffix, model, **options)
            self._handled.append((sub, handler))
            return sub
        if self._failures is None:
            self._failures = Mailbox(self.clock.activity, 1, lossless=True)
        failures = self._failures

        def call(_key: str, msg: M) -> None:
            if len(failures):
                return  # the agent has failed: it handles nothing until restarted
            try:
                handler(msg)
            except Exception as exc:  # the agent's crash, not the publisher's
                failures.put(exc)

        return self.subscribe(suffix, model, callback=call, **options)

    async def serve(self) -> None:
        """Until cancelled: run the handlers given to :meth:`handle`; raise the first exception one raises."""
        if self.clock.simulated:
            if self._failures is None:
                self._failures = Mailbox(self.clock.activity, 1, lossless=True)
            raise await self._failures.get()

        async def pump(sub: "Subscription[Any]", handler: Callable[[Any], None]) -> None:
            async for _key, msg in sub:
                handler(msg)

        if not self._handled:
            await asyncio.Event().wait()  # nothing to handle: wait to be cancelled
        elif len(self._handled) == 1:
            await pump(*self._handled[0])
        else:
            async with asyncio.TaskGroup() as tg:
                for sub, handler in self._handled:
                    tg.create_task(pump(sub, handler))

    def event(self, kind: str, text: str, severity: Severity = "info", **data: JsonValue) -> None:
        """Publish an event on ``event/<first part of kind>``."""
        self.publish(f"event/{kind.split('.', 1)[0]}",
                     Event(t=self.clock.now(), kind=kind, severity=severity, source=self.name, text=text, data=data))

    def represent(
        self,
        kind: str,
        value: dict[str, JsonValue],
        confidence: float,
        context: AcquisitionContext | None = None,
        *,
        valid: bool = True,
        reason: str = "",
    ) -> Representation:
        """Publish a representation on ``rep/<kind>/<this agent>`` and return it."""
        now = self.clock.now()
        rep = make_representation(kind, self.name, now, self._seq, value, confidence,
                                  context or make_context(now), valid, reason)
        self._seq += 1
        self.bus.publish(f"{self.root}/rep/{kind}/{self.name}", rep)
        return rep

    def _close_subscriptions(self) -> None:
        for sub in self._subs:
            sub.close()
        self._subs.clear()
        self._handled.clear()
        self._failures = None  # a restarted agent starts without its predecessor's failure


class Agent(Generic[P]):
    """Subclass this to write an agent.

    Class attributes declare what the runtime needs to know:

    - ``Params``: the pydantic parameter model (``extra="forbid"``); name it also as the type argument,
      ``class Sonar(Agent[SonarParams])``, and ``self.params`` is typed as it;
    - ``loop``: ``"fast"``, ``"slow"``, ``"event"``, or a rate in Hz;
    - ``overrun``: what a periodic loop does when a step ends after the next
      tick was due: ``"skip"`` the missed ticks (each counts as a deadline
      miss) or ``"catch_up"`` (run them back to back, each late one counted);
    - ``actuates``: True for an agent that publishes actuator commands. Such an
      agent must obey the safety envelope, so a mission with a ``safety``
      section refuses at load one that is not an
      :class:`~eaauvs._action.ActionAgent` (the base that obeys it, and sets
      this). The vehicle takes commands; it does not actuate;
    - ``tunable``: parameter name -> (low, high), the parameters an operator may
      change while the agent runs (``operator/param``, checked against these
      bounds by the interface agent); the agent must read them from
      ``self.params`` when it uses them, not copy them in ``setup``.

    A periodic agent overrides :meth:`step` (plain or ``async``); an
    event-driven one overrides :meth:`run`. :meth:`safe` puts actuators in
    their safe state; the runtime calls it when the agent stops for any reason.
    """

    Params: ClassVar[type[BaseModel]] = NoParams
    loop: ClassVar[LoopName | float] = "fast"
    overrun: ClassVar[Overrun] = "skip"
    description: ClassVar[str] = ""
    actuates: ClassVar[bool] = False
    tunable: ClassVar[dict[str, tuple[float, float]]] = {}

    def __init__(self, ctx: AgentContext, params: P) -> None:
        self.ctx = ctx
        self.params: P = params

    async def setup(self) -> None:
        """Called once before the first step (and again after a restart)."""

    def step(self) -> None | Awaitable[None]:
        """One periodic step, at t0 + k*dt on the clock."""

    async def run(self) -> None:
        """For event-driven agents: run until cancelled."""
        raise NotImplementedError(f"{type(self).__name__} declares loop='event' but does not override run()")

    async def teardown(self) -> None:
        """Called once when the agent stops, whatever the reason."""

    def safe(self) -> None:
        """Put what this agent commands into its safe state (synchronous)."""

    def params_changed(self) -> None:
        """Called after an operator changed one of the ``tunable`` parameters (``self.params`` holds it)."""


class Vehicle(Agent):
    """A plant or hardware driver: publishes sensor samples and truth, takes commands.

    It is one more participant on the bus, registered under ``eaauvs.vehicles``.
    ``environment`` is the mission's environment section.
    """

    loop: ClassVar[LoopName | float] = 100.0
    #: parameters of the safety envelope that this kind of vehicle needs, taken where the mission's
    #: ``safety`` does not give them: e.g. a torpedo's hold and surface speeds (its fins steer only with way on)
    safety_defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, ctx: AgentContext, params: BaseModel, environment: Any = None,
                 faults: Any = ()) -> None:
        super().__init__(ctx, params)
        self.environment = environment
        self.faults = list(faults)
