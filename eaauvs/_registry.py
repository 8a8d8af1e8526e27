"""The plug-in registry over entry points.

Three groups: ``eaauvs.agents``, ``eaauvs.vehicles`` and ``eaauvs.behaviours``.
The built-ins register through the same entry points as any third-party
plug-in. Each plug-in is checked when it is loaded (:func:`check_plugin`): it
must be a class of the group's base, implement what that base leaves to it,
and carry a valid pydantic parameter model. A refusal is one sentence that
names the plug-in, the problem, and the entry point and distribution it came
from. A plug-in that cannot be imported is refused the same way. Two
plug-ins with one name in a group is an error that names both, never a
silent override.

Loading is lazy where it can be: :meth:`Registry.from_entry_points` reads
the entry points' names (no import), loads and checks at once every plug-in
of another distribution (an installed plug-in that cannot register is an
error even for a mission that does not use it), and loads a built-in
plug-in of eaauvs's own distribution when it is first asked for by name
(:meth:`Registry.get`) or listed (:meth:`Registry.all`): a mission imports
the modules of the plug-ins it uses, not the plants, kernels and OpenCV of
the others. The project's tests load and check every built-in.
"""

from __future__ import annotations

import importlib.metadata as md
import inspect
import math
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError

from ._action import ActionAgent
from ._agent import Agent, Vehicle
from ._behaviour import Behaviour
from ._errors import BusError, PluginError
from ._keys import check_name
from ._messages import Message
from ._perception import PerceptionAgent

__all__ = ["Plugin", "Registry", "GROUPS", "check_plugin"]

GROUPS = {"agents": "eaauvs.agents", "vehicles": "eaauvs.vehicles", "behaviours": "eaauvs.behaviours"}
BASES: dict[str, type] = {"agents": Agent, "vehicles": Vehicle, "behaviours": Behaviour}


@dataclass(frozen=True)
class Plugin:
    group: str
    name: str
    obj: Any
    origin: str  # "entry point 'x = mod:Cls' of distribution 'dist 1.0'" or "registered by code"

    @property
    def params_model(self) -> type[BaseModel] | None:
        return getattr(self.obj, "Params", None)

    def summary(self) -> str:
        doc = inspect.getdoc(self.obj) or ""
        return getattr(self.obj, "description", "") or (doc.splitlines()[0] if doc else "")


def _overrides(obj: type, base: type, method: str) -> bool:
    return getattr(obj, method, None) is not getattr(base, method)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()).split(" For further information visit ", 1)[0]  # pydantic's link
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _names(value: Any) -> bool:
    return isinstance(value, (tuple, list)) and all(isinstance(v, str) and v for v in value)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


_OPAQUE_TYPES = frozenset({"is-instance", "is-subclass", "callable"})  # core schemas without a JSON Schema


def _opaque(schema: Any) -> bool:
    """Whether a pydantic core schema holds a type that JSON Schema cannot describe, unless told how."""
    stack = [schema]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            kind, metadata = node.get("type"), node.get("metadata")
            if isinstance(kind, str) and kind in _OPAQUE_TYPES and not (
                    isinstance(metadata, dict) and metadata.get("pydantic_js_functions")):
                return True
            stack.extend(node.values())
        elif isinstance(node, (list, tuple)):
            stack.extend(node)
    return False


def _params_problem(params: Any) -> str | None:
    """What is wrong with a plug-in's ``Params``, or None."""
    if not (inspect.isclass(params) and issubclass(params, BaseModel)):
        return "lacks a Params class derived from pydantic.BaseModel (derive it from eaauvs.Params)"
    if params.model_config.get("extra") != "forbid":
        return "has a Params model without extra='forbid'; set it, so that a typo in a mission is an error"
    if _opaque(params.__pydantic_core_schema__):
        try:  # the full generation costs a few ms a model, so only where it may fail
            params.model_json_schema()
        except Exception as exc:  # pydantic's PydanticInvalidForJsonSchema and friends
            return (f"has a Params model with no JSON Schema, so missions cannot be checked against it "
                    f"({_one_line(exc)}); give every field a type pydantic can describe")
    defaults = {n: f.get_default(call_default_factory=True) for n, f in params.model_fields.items()
                if not f.is_required()}
    try:
        params.model_validate(defaults)
    except ValidationError as exc:
        for err in exc.errors(include_url=False):
            if err["type"] == "missing":
                continue  # a required parameter: the mission gives it
            msg = str(err["msg"]).removeprefix("Value error, ")
            if not err["loc"]:  # the model's own validator
                return f"has defaults that its Params model's validator refuses: {msg}"
            where = ".".join(str(p) for p in err["loc"])
            return f"has an invalid default for its parameter {where!r}: {msg} (got {err.get('input')!r})"
    except Exception as exc:  # a validator of the plug-in's own that raises something else
        return f"has a Params model that cannot be built from its defaults ({_one_line(exc)})"
    return None


def _tunable_problem(obj: type, params: type[BaseModel]) -> str | None:
    tunable = getattr(obj, "tunable", {})
    if not isinstance(tunable, dict):
        return f"declares tunable={tunable!r}; expected a map of parameter names to (low, high) bounds"
    for key, bounds in tunable.items():
        if key not in params.model_fields:
            have = ", ".join(params.model_fields) or "none"
            return f"declares the tunable parameter {key!r}, which its Params model lacks (it has: {have})"
        if not (isinstance(bounds, (tuple, list)) and len(bounds) == 2 and all(_number(b) for b in bounds)
                and bounds[0] < bounds[1]):
            return f"declares the bounds {bounds!r} for its tunable parameter {key!r}; expected (low, high) " \
                   "numbers with low < high"
    return None


def _agent_problem(obj: type) -> str | None:
    loop = getattr(obj, "loop", None)
    if not (loop in ("fast", "slow", "event") or (_number(loop) and loop > 0)):
        return f"declares loop={loop!r}; expected 'fast', 'slow', 'event' or a rate in Hz"
    if issubclass(obj, PerceptionAgent):
        kinds = getattr(obj, "kinds", ())
        if not _names(kinds):
            return f"declares kinds={kinds!r}; expected the names of the representation kinds it produces"
        model = getattr(obj, "sample_model", None)
        if model is not None and not (inspect.isclass(model) and issubclass(model, Message)):
            return f"declares sample_model={model!r}, which is not a message model (an eaauvs.Message subclass)"
        if not (_overrides(obj, PerceptionAgent, "on_sample") or _overrides(obj, PerceptionAgent, "run")
                or _overrides(obj, PerceptionAgent, "process")):
            return "does not implement on_sample(sample), what it does with each sample (or override run())"
    elif issubclass(obj, ActionAgent):
        for method in ("setpoint_ranges", "control"):
            if not _overrides(obj, ActionAgent, method):
                what = "the setpoints it tracks" if method == "setpoint_ranges" else "its control law"
                return f"does not implement {method}(), {what}"
        actuators = getattr(obj, "actuators", None)
        if not (isinstance(actuators, dict) and all(isinstance(k, str) and k and _number(v)
                                                    for k, v in actuators.items())):
            return f"declares actuators={actuators!r}; expected a map of the actuators it commands to their " \
                   "safe values (numbers)"
    if loop == "event" and not _overrides(obj, Agent, "run"):
        return "declares loop='event' but does not override run()"
    return None


def _vehicle_problem(obj: type) -> str | None:
    loop = getattr(obj, "loop", None)
    if not (_number(loop) and loop > 0):
        return f"declares loop={loop!r}; a vehicle runs periodically: give its rate in Hz"
    if not isinstance(getattr(obj, "safety_defaults", {}), dict):
        return "declares safety_defaults that are not a dict of the safety envelope's parameters"
    return None


def _behaviour_problem(obj: type) -> str | None:
    uses = getattr(obj, "uses", None)
    if not isinstance(uses, dict) or not all(isinstance(k, str) and _number(w) and w >= 0 for k, w in uses.items()):
        return f"declares uses={uses!r}; expected a map of representation kinds to non-negative weights"
    proposes = getattr(obj, "proposes", None)
    if not _names(proposes) or not proposes:
        return "proposes no setpoint; declare the variables of its control law in 'proposes'"
    if not _overrides(obj, Behaviour, "propose"):
        return "does not override propose(), its control law"
    min_score = getattr(obj, "min_score", None)
    if min_score is not None and not (_number(min_score) and min_score >= 0):
        return f"declares min_score={min_score!r}; expected None or a non-negative number"
    return None


def check_plugin(group: str, name: str, obj: Any, origin: str) -> None:
    """Raise :class:`PluginError`, one sentence, if ``obj`` cannot be the plug-in ``name`` of ``group``."""
    where = f"plug-in {name!r} in {group} ({origin})"
    try:
        check_name(name, "name")
    except BusError:
        raise PluginError(f"{where} has a name missions cannot use: use letters, digits, '_', '-' or '.', "
                          "starting with a letter or digit") from None
    if not inspect.isclass(obj):
        raise PluginError(f"{where} is not a class but {type(obj).__name__} {obj!r}")
    base = BASES[group]
    if not issubclass(obj, base):
        raise PluginError(f"{where} is not a subclass of eaauvs.{base.__name__}")
    abstract = sorted(getattr(obj, "__abstractmethods__", ()))
    if abstract:
        raise PluginError(f"{where} does not implement its abstract method{'s' if len(abstract) > 1 else ''} "
                          f"{', '.join(abstract)}")
    params = getattr(obj, "Params", None)
    problem = _params_problem(params)
    if problem is None and group != "behaviours":
        problem = _tunable_problem(obj, params)  # type: ignore[arg-type]
    if problem is None:
        problem = {"agents": _agent_problem, "vehicles": _vehicle_problem, "behaviours": _behaviour_problem}[group](obj)
    if problem is not None:
        raise PluginError(f"{where} {problem}")


class Registry:
    """Plug-ins by group and name; an entry point's plug-in is imported when first needed."""

    #: the distribution whose plug-ins are built in (loaded when first used)
    BUILT_IN = "eaauvs"

    def __init__(self) -> None:
        self._plugins: dict[str, dict[str, Plugin]] = {g: {} for g in GROUPS}
        self._pending: dict[str, dict[str, tuple[md.EntryPoint, str]]] = {g: {} for g in GROUPS}

    @classmethod
    def from_entry_points(cls, load_all: bool = False) -> "Registry":
        """The installed plug-ins: every other distribution's loaded and checked now, the built-ins when first
        used, or all of them now with ``load_all`` (as ``eaauvs agents`` lists them)."""
        reg = cls()
        installed = md.entry_points()
        for group, ep_group in GROUPS.items():
            seen: set[tuple[str, str]] = set()
            for ep in sorted(installed.select(group=ep_group), key=lambda e: (e.name, e.value)):
                dist = getattr(ep, "dist", None)
                dist_name = f"{dist.name} {dist.version}" if dist is not None else "an unknown distribution"
                if (ep.name, ep.value) in seen:  # the same distribution seen twice on sys.path
                    continue
                seen.add((ep.name, ep.value))
                origin = f"entry point '{ep.name} = {ep.value}' of distribution '{dist_name}'"
                reg._refuse_duplicate(group, ep.name, origin)
                reg._pending[group][ep.name] = (ep, origin)
                if load_all or dist is None or dist.name.lower() != cls.BUILT_IN:
                    reg._load(group, ep.name)
        return reg

    def _refuse_duplicate(self, group: str, name: str, origin: str) -> None:
        loaded, pending = self._plugins[group].get(name), self._pending[group].get(name)
        existing = loaded.origin if loaded is not None else pending[1] if pending is not None else None
        if existing is not None:
            raise PluginError(
                f"two plug-ins are named {name!r} in {group}: {existing}, and {origin}; rename one of them"
            )

    def _load(self, group: str, name: str) -> Plugin:
        """Import an entry point's plug-in and check it; the same sentences as when it registers."""
        ep, origin = self._pending[group][name]
        try:
            obj = ep.load()
        except (Exception, SystemExit) as exc:  # any failure of a third-party module's import
            raise PluginError(f"cannot load plug-in {name!r} in {group} ({origin}): {_one_line(exc)}") from exc
        check_plugin(group, name, obj, origin)
        del self._pending[group][name]
        plugin = self._plugins[group][name] = Plugin(group, name, obj, origin)
        return plugin

    def register(self, group: str, name: str, obj: Any, origin: str = "registered by code") -> Plugin:
        if group not in self._plugins:
            raise PluginError(f"unknown plug-in group {group!r}; expected one of {', '.join(GROUPS)}")
        self._refuse_duplicate(group, name, origin)
        check_plugin(group, name, obj, origin)
        plugin = self._plugins[group][name] = Plugin(group, name, obj, origin)
        return plugin

    def names(self, group: str) -> list[str]:
        """The names registered in a group, without loading any plug-in."""
        return sorted(self._plugins[group].keys() | self._pending[group].keys())

    def get(self, group: str, name: str) -> Plugin | None:
        """The plug-in, loaded and checked if it was not yet (:class:`PluginError` if it cannot be), or None."""
        plugin = self._plugins[group].get(name)
        if plugin is None and name in self._pending[group]:
            plugin = self._load(group, name)
        return plugin

    def all(self, group: str) -> list[Plugin]:
        """Every plug-in of a group, loaded, by name."""
        return [p for n in self.names(group) if (p := self.get(group, n)) is not None]
