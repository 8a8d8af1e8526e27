"""The base of action agents: setpoints in, actuator commands out, on the fast loop.

An action agent runs low-level controllers. It never decides *what* to do:
it tracks the setpoints (``setpoint/<variable>``, :class:`~eaauvs._messages.Setpoint`)
that the decision agent's behaviours propose, or that a script publishes, and
it obeys the safety envelope (``safety/state``) first. This base gives every
action agent, the same way:

- **setpoint checks**: each variable has a range (:class:`SetpointRange`). A
  NaN, an infinity or an out-of-range value is refused when it arrives, the
  last valid setpoint is held, and a ``setpoint.refused`` warning event says
  so (at most one a second per variable, with the count);
- **freshness**: a setpoint older than ``setpoint_timeout`` (s) is dropped
  with a ``setpoint.stale`` event, and that controller goes to its safe
  output: a controller never chases a reference whose author has gone;
- **the decision agent's choice**: a setpoint proposed by a behaviour is
  dropped as soon as ``behaviour/active`` no longer lists that behaviour
  (inhibited, completed, or the plan has ended), so a task that ends leaves
  no reference behind;
- **default targets**: an agent may take standing targets from its mission
  parameters (:meth:`ActionAgent.default_setpoints`, e.g. depth-hold's
  ``target``); a variable with no setpoint in force (none yet, stale, or its
  behaviour no longer active) then tracks its default instead of going to its
  safe output. The envelope's override still comes before it;
- **the safety envelope**: at ``hold`` and ``surface`` the envelope's
  ``override`` setpoints take precedence over everyone else's; at
  ``all_stop`` the agent commands its safe state and nothing else until the
  envelope clears (the envelope is independent of the decision agent, so a
  crashed decision agent cannot keep a vehicle from surfacing), with the
  hooks :meth:`ActionAgent.on_all_stop` and :meth:`ActionAgent.on_all_stop_cleared`
  to reset controllers; an envelope once heard that falls silent for
  ``safety_timeout`` s raises a ``safety.envelope_silent`` error event, and its
  last state stays in force (a dead envelope never releases an all-stop);
- **publishing**: :meth:`ActionAgent.control` returns ``{actuator: value}``;
  the base publishes each as an :class:`~eaauvs._messages.ActuatorCommand`.

Subclasses declare ``actuators`` (name -> safe value) and implement
:meth:`setpoint_ranges` and :meth:`control`. Every agent that publishes
actuator commands should be one (the base sets ``actuates``): a mission with a
safety envelope refuses at load an agent that declares ``actuates`` without
being one (:func:`eaauvs._mission.load_mission`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Generic, TypeVar

from pydantic import Field, PositiveFloat

from ._agent import Agent, Params
from ._messages import ActiveBehaviours, Representation, SafetyState, Setpoint, make_command

__all__ = ["ActionAgent", "ActionParams", "SetpointRange", "SetpointInput"]


@dataclass(frozen=True)
class SetpointRange:
    low: float
    high: float
    unit: str
    wrap: bool = False  # an angle: any finite value is taken modulo 2 pi into [-pi, pi)


class ActionParams(Params):
    setpoint_timeout: PositiveFloat | None = Field(
        5.0, description="s; a setpoint not renewed for this long is dropped (none: setpoints never expire); "
                         "a refused value does not renew it: the last valid one is held until then")
    safety_timeout: PositiveFloat = Field(
        3.0, description="s without a safety/state, once one was heard, before an error event says the "
                         "envelope is silent (its last state stays in force)")


_UNREAD = object()  # not looked up yet in this control step


class SetpointInput:
    """The checked, current setpoints of one action agent (see the module doc)."""

    def __init__(self, agent: "ActionAgent", ranges: dict[str, SetpointRange], timeout: float | None,
                 defaults: dict[str, float] | None = None) -> None:
        self.agent = agent
        self.ctx = agent.ctx
        self.ranges = ranges
        self.timeout = timeout
        self.set_defaults(defaults or {})
        self.values: dict[str, float] = {}
        self.stamps: dict[str, float] = {}
        self.sources: dict[str, str] = {}
        self.refused: dict[str, int] = {}
        self._last_warning: dict[str, float] = {}
        self.safety: SafetyState | None = None
        self.safety_seen_t = 0.0
        self.safety_silent = False
        for var in ranges:
            self.ctx.subscribe(f"setpoint/{var}", Setpoint, callback=self._on_setpoint)
        self.ctx.subscribe("safety/state", SafetyState, callback=self._on_safety)
        self.ctx.subscribe("behaviour/active", ActiveBehaviours, callback=self._on_active)
        self.behaviours: dict[str, str] = {}  # variable -> the behaviour that proposed it ('' for a script)

    def set_defaults(self, defaults: dict[str, float]) -> None:
        """The agent's standing targets (from its parameters), checked against the ranges it accepts."""
        checked = {}
        for var, value in defaults.items():
            rng = self.ranges[var]
            if not (math.isfinite(value) and (rng.wrap or rng.low <= value <= rng.high)):
                raise ValueError(f"{self.ctx.name}: its default {var} {value!r} {rng.unit} is outside the range it "
                                 f"accepts, [{rng.low:g}, {rng.high:g}] {rng.unit}")
            checked[var] = math.remainder(value, math.tau) if rng.wrap else value
        self.defaults = checked  # variable -> the agent's standing target (mission parameters)
    def _on_setpoint(self, key: str, sp: Setpoint) -> None:
        var = key.rsplit("/", 1)[-1]
        rng = self.ranges.get(var)
        if rng is None:
            return
        value = sp.value
        if math.isfinite(value) and rng.wrap:
            value = math.remainder(value, math.tau)
        if not math.isfinite(value) or not rng.low <= value <= rng.high:
            self.refuse(var, value, sp.source or sp.behaviour or "?")
            return
        self.values[var] = value
        self.stamps[var] = self.ctx.now()
        self.sources[var] = sp.behaviour or sp.source
        self.behaviours[var] = sp.behaviour

    def refuse(self, var: str, value: float, source: str) -> None:
        rng = self.ranges[var]
        self.refused[var] = self.refused.get(var, 0) + 1
        now = self.ctx.now()
        if now - self._last_warning.get(var, -math.inf) < 1.0:
            return
        self._last_warning[var] = now
        held = self.values.get(var)
        holding = f"holding {held:g} {rng.unit}" if held is not None else "no valid setpoint yet: safe output"
        self.ctx.event("setpoint.refused", f"{self.ctx.name}: refused {var} = {value!r} from {source} (expected a "
                       f"finite value in [{rng.low:g}, {rng.high:g}] {rng.unit}); {holding}; "
                       f"{self.refused[var]} refused so far", "warning", variable=var,
                       value=value if math.isfinite(value) else str(value), count=self.refused[var])

    def _on_safety(self, key: str, state: SafetyState) -> None:
        self.safety = state
        self.safety_seen_t = self.ctx.now()
        if self.safety_silent:
            self.safety_silent = False
            self.ctx.event("safety.envelope_back", f"{self.ctx.name}: the safety envelope is heard again "
                           f"({state.level})", "info")

    def check_envelope(self, timeout: float) -> None:
        """Once the envelope has been heard, say so when it falls silent; its last state stays in force
        (an all-stop stays an all-stop: a dead envelope must not release the vehicle)."""
        if self.safety is None or self.safety_silent or self.ctx.now() - self.safety_seen_t <= timeout:
            return
        self.safety_silent = True
        self.ctx.event("safety.envelope_silent", f"{self.ctx.name}: no safety/state for {timeout:g} s; its last "
                       f"state ({self.safety.level}) stays in force", "error", level=self.safety.level)

    def _on_active(self, key: str, active: ActiveBehaviours) -> None:
        running = set(active.behaviours)
        for var, behaviour in list(self.behaviours.items()):
            if behaviour and behaviour not in running and var in self.values:
                del self.values[var]  # its author was inhibited or has ended: that loop goes to its safe output

    @property
    def all_stop(self) -> bool:
        return self.safety is not None and self.safety.level == "all_stop"

    @property
    def overriding(self) -> bool:
        """True while the envelope is at hold or surface (its override setpoints come first)."""
        return self.safety is not None and self.safety.level in ("hold", "surface")

    def get(self, var: str) -> float | None:
        """The setpoint in force: the envelope's override, else the newest valid one, else the agent's default
        target, else None."""
        s = self.safety
        if s is not None and s.level in ("hold", "surface") and var in s.override:
            value = s.override[var]
            rng = self.ranges[var]
            return math.remainder(value, math.tau) if rng.wrap else min(rng.high, max(rng.low, value))
        value = self.values.get(var)
        default = self.defaults.get(var)
        if value is None:
            return default
        if self.timeout is not None and self.ctx.now() - self.stamps[var] > self.timeout:
            del self.values[var]
            then = ("goes to its safe output" if default is None else
                    f"returns to its default {default:g} {self.ranges[var].unit}")
            self.ctx.event("setpoint.stale", f"{self.ctx.name}: no {var} setpoint for {self.timeout:g} s "
                           f"(last from {self.sources.get(var) or '?'}); that controller {then}",
                           "warning", variable=var)
            return default
        return value

    def overridden(self, var: str) -> bool:
        s = self.safety
        return s is not None and s.level in ("hold", "surface") and var in s.override


AP = TypeVar("AP", bound=ActionParams)


class ActionAgent(Agent[AP], Generic[AP]):
    """Fast-loop controller from setpoints to actuators. Subclasses implement ``setpoint_ranges`` and ``control``."""

    Params: ClassVar[type[Params]] = ActionParams
    loop = "fast"
    actuates = True
    actuators: ClassVar[dict[str, float]] = {}  # actuator name -> safe value (in its unit)
    units: ClassVar[dict[str, str]] = {}  # actuator name -> the unit its commands carry ('' where not given)

    async def setup(self) -> None:
        timeout = getattr(self.params, "setpoint_timeout", None)
        self.setpoints = SetpointInput(self, self.setpoint_ranges(), timeout, self.default_setpoints())
        self.last_t: float | None = None
        self.stopped = False
        self.stale: set[str] = set()  # loops at their safe output for want of a measurement
        self.seen: set[str] = set()  # loops that have had their measurement once
        self._actuator_keys: dict[str, tuple[str, str]] = {}  # actuator name -> (its full key, its unit)
        # the best representations read in the current control step, by (kind, max age); None between steps
        self._best: dict[tuple[str, float], Representation | None] | None = None
        await self.prepare()

    async def prepare(self) -> None:
        """Subclass hook for extra setup (controllers, subscriptions)."""

    # -- measurements, for the subclasses' loops -------------------------------------------------------------

    def _read(self, kind: str, fields: tuple[str, ...], max_age: float) -> tuple[float, ...] | None:
        """The named numeric fields of the best valid ``kind`` no older than ``max_age``, or None if any is
        missing or not finite."""
        best = self._best
        if best is None:  # outside a control step
            rep = self.ctx.reps.best(kind, max_age=max_age)
        else:  # within one, each (kind, max_age) is looked up once (two loops may read one representation)
            ident = (kind, max_age)
            rep = best.get(ident, _UNREAD)
            if rep is _UNREAD:
                rep = best[ident] = self.ctx.reps.best(kind, max_age=max_age)
        if rep is None:
            return None
        value = rep.value  # type: ignore[union-attr]
        values = []
        for name in fields:
            v = value.get(name)
            if type(v) is float:  # the common case; v - v is 0.0 exactly when v is finite
                if v - v != 0.0:
                    return None
            elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                return None
            else:
                v = float(v)
            values.append(v)
        return tuple(values)

    def _surge(self, max_age: float) -> float | None:
        """The surge u (m/s): the DVL's ``velocity``, else the ``navigation`` estimate's."""
        for kind in ("velocity", "navigation"):
            got = self._read(kind, ("u",), max_age)
            if got is not None:
                return got[0]
        return None

    def _measured(self, loop: str, values: object, what: str) -> bool:
        """True when ``loop`` has its measurement; an event once when it goes missing (after it was seen:
        none yet at the start is no news) and once when it is back."""
        if values is None:
            if loop in self.seen and loop not in self.stale:
                self.stale.add(loop)
                self.ctx.event("autopilot.measurement_stale", f"{self.ctx.name}: no fresh {what}; the {loop} loop "
                               f"goes to its safe output", "warning", loop=loop)
            return False
        self.seen.add(loop)
        if loop in self.stale:
            self.stale.discard(loop)
            self.ctx.event("autopilot.resumed", f"{self.ctx.name}: {what} back; the {loop} loop resumes",
                           "info", loop=loop)
        return True

    def on_all_stop(self) -> None:
        """Called once when the envelope's all-stop begins: reset integrators here, so nothing winds up."""

    def on_all_stop_cleared(self) -> None:
        """Called once when the all-stop clears, before the first control step after it."""

    def params_changed(self) -> None:
        """An operator changed a tunable parameter: the standing targets follow it."""
        setpoints = getattr(self, "setpoints", None)
        if setpoints is not None:
            setpoints.set_defaults(self.default_setpoints())

    def default_setpoints(self) -> dict[str, float]:
        """Standing targets from the mission parameters, tracked when no setpoint is in force (none by default:
        that loop goes to its safe output)."""
        return {}

    def setpoint_ranges(self) -> dict[str, SetpointRange]:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must say which setpoints it tracks (setpoint_ranges)")

    def control(self, now: float, dt: float) -> dict[str, float]:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must implement control(now, dt)")

    def step(self) -> None:
        ctx = self.ctx
        now = ctx.now()
        dt = now - self.last_t if self.last_t is not None else (ctx.period or 0.02)
        self.last_t = now
        self.setpoints.check_envelope(getattr(self.params, "safety_timeout", 3.0))
        if self.setpoints.all_stop:
            if not self.stopped:
                self.stopped = True
                self.on_all_stop()
            self.safe()
            return
        if self.stopped:
            self.stopped = False
            self.on_all_stop_cleared()
        self._best = {}
        try:
            commands = self.control(now, dt) if dt > 0.0 else {}
        finally:
            self._best = None
        publish, keys, source = ctx.bus.publish, self._actuator_keys, ctx.name
        for name, value in commands.items():
            known = keys.get(name)
            if known is None:
                known = keys[name] = (ctx.key(f"actuator/{name}"), self.units.get(name, ""))
            publish(known[0], make_command(now, value, source, known[1]))

    def safe(self) -> None:
        now = self.ctx.now()
        for name, value in self.actuators.items():
            self.ctx.publish(f"actuator/{name}", make_command(now, float(value), self.ctx.name,
                                                              self.units.get(name, "")))
