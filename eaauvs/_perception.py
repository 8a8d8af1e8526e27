"""The base of perception agents (the seed's collection processes).

A perception agent turns sensor samples into representations. This base
gives every one of them, the same way:

- **validation**: :meth:`PerceptionAgent.admit` refuses a sample with a NaN,
  an infinity or a value outside its physical range; it is counted, never
  propagated, and reported (at most one event per second);
- **activation**: ``control/<agent>`` messages (:class:`~eaauvs._messages.Control`)
  activate or inhibit it; an inhibited agent drops its samples and publishes
  nothing until activated again;
- **cost**: each processed sample's wall time is measured, and a
  :class:`~eaauvs._messages.ProcessReport` on ``process/<agent>`` says once a
  second how many samples it processed and discarded, its declared cost per
  sample and the load that implies, and (on the wall clock) the measured times.

:func:`acquisition_context` fills the context a representation carries (where and how the vehicle was
when its sample was taken) from what the agent knows and the best valid representations of the rest.

Subclasses declare ``kinds`` (what they produce) and ``cost_s`` (their
declared cost per sample, seconds of one core), subscribe in ``setup`` and
call :meth:`process` around their work (or override :meth:`on_sample`).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any, ClassVar, Generic, Iterable, TypeVar

from ._agent import Agent, Params
from ._messages import AcquisitionContext, Control, Message, ProcessReport, make_context

if TYPE_CHECKING:
    from ._representations import RepresentationDB

__all__ = ["PerceptionAgent", "PerceptionParams", "acquisition_context", "CONTEXT_MAX_AGE_S"]

Vec3 = tuple[float, float, float]
CONTEXT_MAX_AGE_S = 1.0  # s: older representations do not fill a sample's context


class PerceptionParams(Params):
    start_active: bool = True


PP = TypeVar("PP", bound=PerceptionParams)


class PerceptionAgent(Agent[PP], Generic[PP]):
    """Event-driven by default: ``on_sample`` is called for each sample on ``sensor``."""

    Params: ClassVar[type[Params]] = PerceptionParams
    loop = "event"
    kinds: ClassVar[tuple[str, ...]] = ()
    sensor: ClassVar[str] = ""
    sample_model: ClassVar[type[Message] | None] = None
    cost_s: ClassVar[float] = 1e-5
    report_period: ClassVar[float] = 1.0

    async def setup(self) -> None:
        ctx = self.ctx
        self.active = bool(getattr(self.params, "start_active", True))
        self.processed = 0
        self.discarded = 0
        self._window_processed = 0
        self._window_discarded = 0
        self._wall: list[float] = []
        self._timed = not ctx.clock.simulated  # wall times per sample, reported on the wall clock only
        self._last_report = ctx.now()
        self._last_warning = -math.inf
        self.control = ctx.subscribe(f"control/{ctx.name}", Control, callback=self._on_control)
        self.samples = (self.sample_subscription(f"sensor/{self.sensor}", self.sample_model)
                        if self.sensor and self.sample_model is not None else None)
        await self.prepare()

    def sample_subscription(self, suffix: str, model: type[Message]) -> Any:
        """The samples on ``suffix``, each to :meth:`process` (see :meth:`AgentContext.handle`)."""
        return self.ctx.handle(suffix, model, self.process)

    async def prepare(self) -> None:
        """Subclass hook for extra setup."""

    def _on_control(self, key: str, msg: Control) -> None:
        active = msg.action == "activate"
        if active != self.active:
            self.active = active
            done = "activated" if active else "inhibited"
            self.ctx.event(f"perception.{done}", f"{self.ctx.name} {done} by {msg.by or '?'}: {msg.reason}",
                           "info", agent=self.ctx.name)

    async def run(self) -> None:
        assert self.samples is not None, f"{type(self).__name__} names no sensor; override run()"
        await self.ctx.serve()

    def process(self, sample: Any) -> None:
        """Time one sample through :meth:`on_sample`, if active; report periodically."""
        now = self.ctx.now()
        if self.active:
            if self._timed:
                w0 = time.perf_counter()
                self.on_sample(sample)
                self._wall.append(time.perf_counter() - w0)
            else:  # the simulated clock: the report leaves wall times out, so they are not taken
                self.on_sample(sample)
            self.processed += 1
            self._window_processed += 1
        if now - self._last_report >= self.report_period:
            self._report(now)

    def on_sample(self, sample: Any) -> None:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must implement on_sample() or override run()")

    def admit(self, values: Iterable[tuple[str, float | None, float, float]]) -> bool:
        """True when every (name, value, low, high) is finite and within [low, high]; else count and refuse."""
        for name, value, low, high in values:
            if value is None:
                continue
            if not math.isfinite(value) or not low <= value <= high:
                self.discarded += 1
                self._window_discarded += 1
                now = self.ctx.now()
                if now - self._last_warning >= 1.0:
                    self._last_warning = now
                    self.ctx.event("sensor.implausible", f"{self.ctx.name}: discarded a sample with {name} = "
                                   f"{value!r} (physical range [{low:g}, {high:g}]); {self.discarded} so far",
                                   "warning", agent=self.ctx.name, field=name)
                return False
        return True

    def _report(self, now: float) -> None:
        period = max(1e-9, now - self._last_report)
        wall = self._wall
        show_wall = not self.ctx.clock.simulated
        self.ctx.publish(f"process/{self.ctx.name}", ProcessReport(
            t=now, agent=self.ctx.name, kinds=list(self.kinds), active=self.active,
            processed=self._window_processed, discarded=self._window_discarded, cost_s=self.cost_s,
            load=self.cost_s * self._window_processed / period,
            wall_mean_s=(sum(wall) / len(wall)) if (show_wall and wall) else None,
            wall_max_s=max(wall) if (show_wall and wall) else None))
        self._last_report = now
        self._window_processed = self._window_discarded = 0
        self._wall = []


def acquisition_context(reps: "RepresentationDB", stamp: float, *, position: Vec3 | None = None,
                        depth: float | None = None, attitude: Vec3 | None = None, altitude: float | None = None,
                        max_age: float = CONTEXT_MAX_AGE_S) -> AcquisitionContext:
    """The context of a sample taken at ``stamp``: what the caller knows, the rest from the best valid
    representations no older than ``max_age`` (s)."""
    if position is None:
        nav = reps.best("navigation", max_age=max_age)
        if nav is not None:
            v = nav.value
            position = (float(v["x"]), float(v["y"]), float(v["z"]))  # type: ignore[arg-type]
    if depth is None:
        rep = reps.best("depth", max_age=max_age)
        if rep is not None:
            depth = float(rep.value["depth"])  # type: ignore[arg-type]
    if attitude is None:
        rep = reps.best("attitude", max_age=max_age)
        if rep is not None:
            v = rep.value
            attitude = (float(v["phi"]), float(v["theta"]), float(v["psi"]))  # type: ignore[arg-type]
    if altitude is None:
        rep = reps.best("altitude", max_age=max_age)
        if rep is not None:
            altitude = float(rep.value["altitude"])  # type: ignore[arg-type]
    return make_context(stamp, position, depth, attitude, altitude)
