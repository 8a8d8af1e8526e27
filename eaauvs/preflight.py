"""Preflight: a mission checked against its own safety envelope, its vehicle and its environment, before it runs.

:func:`load_mission` calls :func:`preflight` once the file is otherwise valid.
It asks the plug-ins what their parameters declare, through optional
classmethods, and checks every declaration against the limits and the vehicle:

- ``preflight_targets(params)`` on an agent or a behaviour: the depths and
  [north, east] positions it sends the vehicle to (:class:`Target`), the
  actuator commands it publishes or the actuators it drives
  (:class:`Command`), the setpoints it scripts (:class:`SetpointValue`).
  Without it, a behaviour's positions are its ``chart(params)``, and an
  action agent's declarations are :func:`action_targets`: its standing
  setpoints (``default_setpoints``) and the actuators it drives (``actuators``);
- ``preflight_limits(params)`` on an agent: the limits it enforces
  (:class:`Limit`: the safety envelope's ``max_depth``, ``min_altitude``,
  ``region``);
- ``preflight_vehicle(params, environment)`` on a vehicle: its actuators
  with their units and ranges and its initial position (:class:`VehicleFacts`);
- ``preflight_check(params, world)`` on any plug-in: its own checks, as
  ``(check, location, text)`` with the location inside its ``params``, given
  the :class:`World` (limits, actuators, environment, tracked setpoints).

The checks (:data:`CHECKS`) refuse a target at or beyond ``max_depth``, at or
below the sea floor (``environment.bottom_depth``) or within ``min_altitude``
of it, outside the ``region``; a command to an actuator the vehicle lacks or
outside the actuator's range (the plant would clip it); a scripted setpoint,
or a behaviour's every proposal, that no action agent tracks; a setpoint
outside the range its action agents accept (it would be refused when it
arrives); an initial position above the surface, below the sea floor,
beyond the limits or inside an obstacle. Each finding is
``(location, sentence)``; the sentence ends with ``[preflight: <check>]``.

A mission that means one of them lists it under ``preflight.allow``, with the
check's name, optionally the field (``at``, the path the sentence gives, or a
prefix of it), and a ``reason``: it is then a warning that does not fail, as
a linter's ``noqa`` with a justification. An allowance that matches nothing
is itself a warning.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

from pydantic import BaseModel, ValidationError

from ._action import ActionAgent, SetpointRange
from ._behaviour import Behaviour
from ._errors import PluginError
from ._yamlsource import render_loc

if TYPE_CHECKING:
    from ._mission import EnvironmentSpec, Mission
    from ._registry import Registry

__all__ = ["Target", "Command", "SetpointValue", "Limit", "ActuatorRange", "VehicleFacts", "World", "CHECKS",
           "preflight", "action_targets"]

Loc = tuple[Any, ...]

CHECKS = {
    "max_depth": "a target, a depth setpoint or the initial position at or beyond the safety envelope's max_depth",
    "min_altitude": "a target or the initial position within the safety envelope's min_altitude of the sea floor",
    "region": "a waypoint, a station or the initial position outside the safety envelope's region",
    "seabed": "a target or the initial position at or below the sea floor (environment.bottom_depth)",
    "surface": "the initial position above the surface (z < 0 m)",
    "obstacle": "the initial position inside an obstacle of the environment",
    "actuator_name": "a command to, or an action agent driving, an actuator the vehicle does not have",
    "actuator_range": "a command outside the actuator's range, which the plant would clip",
    "setpoint_name": "a scripted setpoint that no action agent of the mission tracks",
    "setpoint_range": "a setpoint outside the range the action agents accept, which they would refuse",
}


@dataclass(frozen=True)
class Target:
    """A place a plug-in's parameters send the vehicle to: a depth (m, positive down), a [north, east]
    position (m, NED), or both. ``loc`` is the parameter it comes from, inside the plug-in's ``params``;
    ``what`` names it in a sentence (e.g. "waypoint 3"); empty: "the target"."""

    loc: Loc
    depth: float | None = None
    position: tuple[float, float] | None = None
    what: str = ""


@dataclass(frozen=True)
class Command:
    """An actuator command a plug-in publishes (``value`` in the actuator's unit), or, with ``value`` None,
    an actuator it drives."""

    loc: Loc
    actuator: str
    value: float | None = None


@dataclass(frozen=True)
class SetpointValue:
    """A setpoint a plug-in publishes from its parameters: ``variable`` (as ``setpoint/<variable>``) at
    ``value`` (SI; a depth setpoint is also a :class:`Target`)."""

    loc: Loc
    variable: str
    value: float


@dataclass(frozen=True)
class Limit:
    """An operating limit an agent enforces: ``max_depth`` or ``min_altitude`` (``value``, m), or
    ``region`` (``distance(north, east)``: m outside the boundary, negative inside; ``text`` describes it).
    ``loc`` is where the limit is given, inside the agent's ``params``."""

    name: str
    loc: Loc
    value: float | None = None
    distance: Callable[[float, float], float] | None = None
    text: str = ""


@dataclass(frozen=True)
class ActuatorRange:
    name: str
    unit: str
    low: float
    high: float


@dataclass(frozen=True)
class VehicleFacts:
    """What a vehicle declares: its actuators (name, unit, range) and its initial position (NED, m), with
    the location of that position inside the vehicle's ``params`` (None: it declares none)."""

    actuators: tuple[ActuatorRange, ...] = ()
    initial: tuple[float, float, float] | None = None
    initial_loc: Loc = ()


@dataclass
class World:
    """What the checks know: the limits in force (each with its location in the file and who enforces it,
    e.g. "the safety envelope"), the vehicle's actuators (None when it declares none), the environment, the
    setpoints the action agents track (variable -> [(the agent's location, its label, the range it accepts)])."""

    vehicle: str
    environment: "EnvironmentSpec"
    limits: list[tuple[Limit, Loc, str]]
    actuators: dict[str, ActuatorRange] | None
    setpoints: dict[str, list[tuple[Loc, str, SetpointRange]]]
    initial: tuple[float, float, float] | None = None

    def named(self, name: str) -> list[tuple[Limit, Loc, str]]:
        """The limits of that name in force, each with its location and who enforces it."""
        return [entry for entry in self.limits if entry[0].name == name]


@dataclass(frozen=True)
class Finding:
    check: str
    loc: Loc
    text: str


def action_targets(cls: type[ActionAgent], params: BaseModel) -> list[Target | Command | SetpointValue]:
    """An action agent's declarations from what it already says: its standing setpoints and its actuators."""
    out: list[Target | Command | SetpointValue] = [Command((), name) for name in cls.actuators]
    defaults = _probe(cls, params, "default_setpoints") or {}
    out += [SetpointValue((), var, float(value)) for var, value in defaults.items()]
    return out


def _probe(cls: type, params: BaseModel, method: str) -> Any:
    """``method()`` of an instance that has only its parameters, or None when it needs more (its context):
    then preflight goes without what it would have said."""
    probe = object.__new__(cls)
    probe.params = params
    try:
        return getattr(probe, method)()
    except Exception:  # a plug-in's method that reads what a probe lacks
        return None


def _hook(cls: type, name: str, *args: Any, one: bool = False) -> list[Any]:
    """What a plug-in's optional preflight classmethod returns, as a list ([] without one; ``one``: it returns
    a single value); its failure is a PluginError."""
    hook = getattr(cls, name, None)
    if hook is None:
        return []
    try:
        got = hook(*args)
        return [got] if one else list(got or [])
    except Exception as exc:
        raise PluginError(f"the plug-in {cls.__module__}.{cls.__qualname__} failed in {name}: "
                          f"{type(exc).__name__}: {exc}") from exc


def _validated(plug: Any, params: Any) -> BaseModel | None:
    model = plug.params_model
    if model is None or not isinstance(params, dict):
        return None
    try:
        return model.model_validate(params)
    except ValidationError:  # reported by the loader's own checks
        return None


def _declarations(cls: type, params: BaseModel) -> list[Any]:
    if getattr(cls, "preflight_targets", None) is not None:
        return _hook(cls, "preflight_targets", params)
    if isinstance(cls, type) and issubclass(cls, ActionAgent):
        return action_targets(cls, params)
    if getattr(cls, "chart", None) is not None:
        points = _hook(cls, "chart", params)
        return [Target((), position=(float(n), float(e)), what=f"point {k + 1} of {len(points)}")
                for k, (n, e) in enumerate(points)]
    return []


# -- the checks ----------------------------------------------------------------------------------------------


def _m(v: float) -> str:
    return f"{v:.4g} m"


def _where(n: float, e: float) -> str:
    return f"(N {n:.4g} m, E {e:.4g} m)"


def _limit_value(world: World, name: str) -> tuple[float, str] | None:
    """The strictest numeric limit of that name in force (the shallowest max_depth, the highest min_altitude)
    and how to name it ("the safety envelope's max_depth of 30 m (safety.max_depth)")."""
    found = [entry for entry in world.named(name) if entry[0].value is not None]
    if not found:
        return None
    lim, loc, who = (min if name == "max_depth" else max)(found, key=lambda entry: float(entry[0].value))  # type: ignore[arg-type]
    return float(lim.value), f"{who}'s {name} of {_m(lim.value)} ({render_loc(loc)})"  # type: ignore[arg-type]


def _check_depth(world: World, loc: Loc, depth: float, what: str) -> list[Finding]:
    out: list[Finding] = []
    bottom = world.environment.bottom_depth
    if (limit := _limit_value(world, "max_depth")) is not None and depth >= limit[0]:
        out.append(Finding("max_depth", loc, f"{what}, {_m(depth)} deep, is at or beyond {limit[1]}; keep it "
                           f"shallower than {_m(limit[0])}"))
    if bottom is not None and depth >= bottom:
        out.append(Finding("seabed", loc, f"{what}, {_m(depth)} deep, is at or below the sea floor at {_m(bottom)} "
                           f"(environment.bottom_depth)"))
    elif bottom is not None and (limit := _limit_value(world, "min_altitude")) is not None \
            and bottom - depth <= limit[0]:
        out.append(Finding("min_altitude", loc, f"{what}, {_m(depth)} deep, is {_m(bottom - depth)} above the sea "
                           f"floor at {_m(bottom)}, within {limit[1]}; keep it shallower than {_m(bottom - limit[0])}"))
    return out


def _check_position(world: World, loc: Loc, north: float, east: float, what: str) -> list[Finding]:
    out = []
    for lim, at, who in world.named("region"):
        outside = lim.distance(north, east) if lim.distance is not None else 0.0
        if outside > 0.0:
            out.append(Finding("region", loc, f"{what} {_where(north, east)} is {_m(outside)} outside {who}'s "
                               f"region ({lim.text}; {render_loc(at)})"))
    return out


def _range_text(a: ActuatorRange) -> str:
    text = f"[{a.low:.4g}, {a.high:.4g}] {a.unit}".rstrip()
    if a.unit == "rad":
        text += f" ({math.degrees(a.low):.4g} to {math.degrees(a.high):.4g} deg)"
    return text


def _check_command(world: World, loc: Loc, cmd: Command, who: str) -> list[Finding]:
    actuators = world.actuators
    if actuators is None:
        return []
    spec = actuators.get(cmd.actuator)
    if spec is None:
        have = ", ".join(f"{a.name} ({a.unit})" if a.unit else a.name for a in actuators.values()) or "none"
        close = difflib.get_close_matches(cmd.actuator, list(actuators), n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        doing = "commands" if cmd.value is not None else "drives"
        return [Finding("actuator_name", loc, f"{who} {doing} the actuator {cmd.actuator!r}, which the "
                        f"{world.vehicle} does not have: its commands would go to a key nobody reads; the "
                        f"{world.vehicle}'s actuators are: {have}{hint}")]
    if cmd.value is None or spec.low <= cmd.value <= spec.high:
        return []
    text = (f"{cmd.value:g} {spec.unit}".rstrip() + f" is outside the range of the {world.vehicle}'s actuator "
            f"{cmd.actuator!r}, {_range_text(spec)}, and the plant would clip it")
    if spec.unit == "rad" and abs(cmd.value) > math.pi / 2 and spec.low <= math.radians(cmd.value) <= spec.high:
        text += (f"; {cmd.value:g} looks like degrees given for radians: {cmd.value:g} deg is "
                 f"{math.radians(cmd.value):.4g} rad")
    return [Finding("actuator_range", loc, text)]


def _check_setpoint(world: World, loc: Loc, sp: SetpointValue, own: tuple[Loc, str] | None,
                    quiet: bool = False) -> list[Finding]:
    """``sp`` against the ranges of the action agents that track it (``own``: only that agent's); unless
    ``quiet``, a setpoint nobody tracks is a finding too."""
    takers = world.setpoints.get(sp.variable, [])
    if own is not None:
        takers = [t for t in takers if t[0] == own[0]]
    elif not takers and not quiet:
        tracked = ", ".join(sorted(world.setpoints)) or "none"
        return [Finding("setpoint_name", loc, f"no action agent of this mission tracks the setpoint "
                        f"{sp.variable!r}, so it would go to a key nobody reads; they track: {tracked}")]
    for at, label, rng in takers:
        if rng.wrap or rng.low <= sp.value <= rng.high:
            continue
        return [Finding("setpoint_range", loc, f"the {sp.variable} setpoint {sp.value:g} {rng.unit} is outside "
                        f"[{rng.low:g}, {rng.high:g}] {rng.unit}, the range {label} accepts: "
                        f"it would be refused when it arrives")]
    return []


def _check_initial(world: World, loc: Loc) -> list[Finding]:
    if world.initial is None:
        return []
    n, e, z = world.initial
    out: list[Finding] = []
    what = "the initial position"
    if z < 0.0:
        out.append(Finding("surface", loc, f"{what} is {_m(-z)} above the surface (z = {z:g} m; NED: z is "
                           f"positive down, 0 at the surface); start at z >= 0"))
    else:
        out += _check_depth(world, loc, z, what)
    out += _check_position(world, loc, n, e, what)
    for i, o in enumerate(world.environment.obstacles):
        if o.type == "sphere":
            inside = math.dist((n, e, z), o.center) < o.radius
        elif o.type == "cylinder":
            inside = (math.hypot(n - o.center[0], e - o.center[1]) < o.radius and o.top <= z
                      and (o.bottom is None or z <= o.bottom))
        else:
            continue  # a wall has no inside
        if inside:
            out.append(Finding("obstacle", loc, f"{what} {_where(n, e)}, {_m(z)} deep, is inside the {o.type} "
                               f"environment.obstacles[{i}]"))
    return out


# -- the mission ---------------------------------------------------------------------------------------------


def _behaviour_sites(data: dict[str, Any]) -> list[tuple[Loc, dict[str, Any]]]:
    """Each behaviour of the plan, with its location in the file as written (a list or a mapping)."""
    plan = data.get("plan")
    if isinstance(plan, list):
        tasks = [(("plan", i), t) for i, t in enumerate(plan)]
    elif isinstance(plan, dict):
        raw = plan.get("tasks")
        tasks = [(("plan", "tasks", i), t) for i, t in enumerate(raw if isinstance(raw, list) else [])]
        raw = plan.get("contingencies")
        tasks += [(("plan", "contingencies", i, "task"), c.get("task")) for i, c in
                  enumerate(raw if isinstance(raw, list) else []) if isinstance(c, dict)]
    else:
        return []
    out = []
    for loc, task in tasks:
        behaviours = task.get("behaviours") if isinstance(task, dict) else None
        for j, b in enumerate(behaviours if isinstance(behaviours, list) else []):
            if isinstance(b, dict):
                out.append((loc + ("behaviours", j), b))
    return out


def preflight(mission: "Mission", data: dict[str, Any], registry: "Registry") -> tuple[list[tuple[Loc, str]],
                                                                                      list[tuple[Loc, str]]]:
    """The problems (refused) and the warnings (allowed by ``preflight.allow``), each ``(location, sentence)``.

    ``data`` is the file as parsed, for the locations; ``mission`` the validated tree. A plug-in whose
    parameters do not validate is skipped here: the loader reports those.
    """
    from ._mission import SAFETY_AGENT  # mission imports this module

    # the plug-ins and their validated parameters, each with the location of its params
    sites: list[tuple[str, Loc, Any, BaseModel]] = []  # (label, params loc, class, params)
    who: dict[Loc, str] = {}  # params loc -> how its limits are named
    for i, spec in enumerate(mission.agents):
        plug = registry.get("agents", spec.type)
        raw = data["agents"][i] if isinstance(data.get("agents"), list) else {}
        params = _validated(plug, raw.get("params", {})) if plug is not None else None
        if params is not None:
            sites.append((f"agents[{i}] ({spec.agent_name})", ("agents", i, "params"), plug.obj, params))  # type: ignore[union-attr]
            who[("agents", i, "params")] = "the safety envelope" if spec.type == SAFETY_AGENT else f"the {spec.type} agent"
    if isinstance(data.get("safety"), dict):
        plug = registry.get("agents", SAFETY_AGENT)
        params = _validated(plug, data["safety"]) if plug is not None else None
        if params is not None:
            sites.append(("the safety envelope", ("safety",), plug.obj, params))  # type: ignore[union-attr]
            who[("safety",)] = "the safety envelope"
    for loc, b in _behaviour_sites(data):
        plug = registry.get("behaviours", b.get("type")) if isinstance(b.get("type"), str) else None
        params = _validated(plug, b.get("params", {})) if plug is not None else None
        if params is not None:
            sites.append((f"the behaviour {b.get('name') or b['type']!r}", loc + ("params",), plug.obj, params))  # type: ignore[union-attr]

    vplug = registry.get("vehicles", mission.vehicle.type)
    vparams = _validated(vplug, mission.vehicle.params) if vplug is not None else None
    facts: VehicleFacts | None = None
    if vparams is not None and getattr(vplug.obj, "preflight_vehicle", None) is not None:  # type: ignore[union-attr]
        facts = (_hook(vplug.obj, "preflight_vehicle", vparams, mission.environment, one=True)  # type: ignore[union-attr]
                 or [None])[0]
    world = World(
        vehicle=mission.vehicle.type, environment=mission.environment,
        limits=[(lim, loc + lim.loc, who.get(loc, label)) for label, loc, cls, params in sites
                for lim in _hook(cls, "preflight_limits", params)],
        actuators=None if facts is None or not facts.actuators else {a.name: a for a in facts.actuators},
        setpoints={},
        initial=facts.initial if facts is not None else None,
    )
    for label, loc, cls, params in sites:
        if isinstance(cls, type) and issubclass(cls, ActionAgent):
            for var, rng in (_probe(cls, params, "setpoint_ranges") or {}).items():
                world.setpoints.setdefault(var, []).append((loc, label, rng))

    findings: list[Finding] = []
    if facts is not None and facts.initial is not None:
        findings += _check_initial(world, ("vehicle", "params") + facts.initial_loc)
    for label, loc, cls, params in sites:
        action = isinstance(cls, type) and issubclass(cls, ActionAgent)
        proposes = tuple(cls.proposes) if isinstance(cls, type) and issubclass(cls, Behaviour) else ()
        if proposes and world.setpoints and not any(v in world.setpoints for v in proposes):
            findings.append(Finding("setpoint_name", loc[:-1] + ("type",), f"{label} proposes "
                                    f"{', '.join(proposes)}, which no action agent of this mission tracks, so it "
                                    f"would steer nothing; they track: {', '.join(sorted(world.setpoints))}"))
        for d in _declarations(cls, params):
            at = loc + d.loc
            if isinstance(d, Target):
                what = d.what or "the target"
                if d.depth is not None and "depth" in proposes:
                    findings += _check_setpoint(world, at, SetpointValue(d.loc, "depth", d.depth), None, quiet=True)
                if d.depth is not None:
                    findings += _check_depth(world, at, d.depth, what)
                if d.position is not None:
                    findings += _check_position(world, at, d.position[0], d.position[1], what)
            elif isinstance(d, Command):
                findings += _check_command(world, at, d, label)
            elif isinstance(d, SetpointValue):
                findings += _check_setpoint(world, at, d, (loc, label) if action else None)
                if d.variable == "depth":
                    findings += _check_depth(world, at, d.value, "the depth setpoint")
        findings += [Finding(name, loc + tuple(rel), text)
                     for name, rel, text in _hook(cls, "preflight_check", params, world)]
    return _allow(mission, _merge(findings))


def _merge(findings: list[Finding]) -> list[Finding]:
    """One finding per check and field: several targets from one parameter (a lawnmower's corners) say so once."""
    first: dict[tuple[str, Loc], int] = {}
    more: dict[int, int] = {}
    out: list[Finding] = []
    for f in findings:
        k = first.get((f.check, f.loc))
        if k is None:
            first[(f.check, f.loc)] = len(out)
            out.append(f)
        else:
            more[k] = more.get(k, 0) + 1
    for k, n in more.items():
        out[k] = Finding(out[k].check, out[k].loc, f"{out[k].text}; and {n} more from this field")
    return out


def _allow(mission: "Mission", findings: list[Finding]) -> tuple[list[tuple[Loc, str]], list[tuple[Loc, str]]]:
    allow = mission.preflight.allow
    used = [False] * len(allow)
    refused: list[tuple[Loc, str]] = []
    allowed: list[tuple[Loc, str]] = []
    for f in findings:
        shown = render_loc(f.loc)
        k = next((k for k, a in enumerate(allow) if a.check == f.check and (
            a.at is None or shown == a.at or shown.startswith(a.at + ".") or shown.startswith(a.at + "["))), None)
        if k is None:
            refused.append((f.loc, f"{f.text} [preflight: {f.check}]"))
        else:
            used[k] = True
            allowed.append((f.loc, f"warning: {f.text} [preflight: {f.check}; allowed by preflight.allow[{k}]: "
                                   f"{allow[k].reason}]"))
    for k, a in enumerate(allow):
        if used[k]:
            continue
        where = f" at {a.at}" if a.at is not None else ""
        known = "" if a.check in CHECKS else f"; the preflight checks are: {', '.join(CHECKS)}"
        allowed.append((("preflight", "allow", k), f"warning: this allowance matches no finding: nothing fails the "
                        f"{a.check!r} check{where}{known}"))
    return refused, allowed
