"""The plug-in registry over entry points.

Three groups: ``eaauvs.agents``, ``eaauvs.vehicles`` and ``eaauvs.behaviours``.
The built-ins register through the same entry points as any third-party
plug-in. Each plug-in is checked when it registers; an error names the
plug-in, what it lacks, and where it came from. Two plug-ins with one name is
an error that names both, never a silent override.
"""

from __future__ import annotations

import importlib.metadata as md
import inspect
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from .agent import Agent, Vehicle
from .behaviour import Behaviour
from .errors import PluginError

__all__ = ["Plugin", "Registry", "GROUPS"]

GROUPS = {"agents": "eaauvs.agents", "vehicles": "eaauvs.vehicles", "behaviours": "eaauvs.behaviours"}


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


def _check(group: str, name: str, obj: Any, origin: str) -> None:
    where = f"plug-in {name!r} in {group} ({origin})"
    if not inspect.isclass(obj):
        raise PluginError(f"{where} is not a class")
    base = {"agents": Agent, "vehicles": Vehicle, "behaviours": Behaviour}.get(group)
    if base is not None and not issubclass(obj, base):
        raise PluginError(f"{where} is not a subclass of eaauvs.{base.__name__}")
    params = getattr(obj, "Params", None)
    if not (inspect.isclass(params) and issubclass(params, BaseModel)):
        raise PluginError(f"{where} lacks a Params class derived from pydantic.BaseModel")
    if params.model_config.get("extra") != "forbid":
        raise PluginError(f"{where}: its Params model must set extra='forbid', so that a typo in a mission is an error")
    if group == "behaviours":
        uses = getattr(obj, "uses", None)
        if not isinstance(uses, dict) or not all(isinstance(k, str) and isinstance(w, (int, float)) and w >= 0
                                                 for k, w in uses.items()):
            raise PluginError(f"{where}: 'uses' must map representation kinds to non-negative weights")
        if not obj.proposes:
            raise PluginError(f"{where} proposes no setpoint; declare the variables of its control law in 'proposes'")
        if obj.propose is Behaviour.propose:
            raise PluginError(f"{where} does not override propose(), its control law")
    elif base is not None:
        loop = getattr(obj, "loop", None)
        if not (loop in ("fast", "slow", "event") or (isinstance(loop, (int, float)) and loop > 0)):
            raise PluginError(f"{where} declares loop={loop!r}; expected 'fast', 'slow', 'event' or a rate in Hz")
        if loop == "event" and obj.run is Agent.run:
            raise PluginError(f"{where} declares loop='event' but does not override run()")


class Registry:
    """Plug-ins by group and name."""

    def __init__(self) -> None:
        self._plugins: dict[str, dict[str, Plugin]] = {g: {} for g in GROUPS}

    @classmethod
    def from_entry_points(cls) -> "Registry":
        reg = cls()
        for group, ep_group in GROUPS.items():
            seen: set[tuple[str, str]] = set()
            for ep in sorted(md.entry_points(group=ep_group), key=lambda e: (e.name, e.value)):
                dist = getattr(ep, "dist", None)
                dist_name = f"{dist.name} {dist.version}" if dist is not None else "an unknown distribution"
                if (ep.name, ep.value) in seen:  # the same distribution seen twice on sys.path
                    continue
                seen.add((ep.name, ep.value))
                origin = f"entry point '{ep.name} = {ep.value}' of distribution '{dist_name}'"
                try:
                    obj = ep.load()
                except Exception as exc:  # any import failure of a third-party module
                    raise PluginError(
                        f"cannot load plug-in {ep.name!r} in {group} ({origin}): {type(exc).__name__}: {exc}"
                    ) from exc
                reg.register(group, ep.name, obj, origin)
        return reg

    def register(self, group: str, name: str, obj: Any, origin: str = "registered by code") -> Plugin:
        if group not in self._plugins:
            raise PluginError(f"unknown plug-in group {group!r}; expected one of {', '.join(GROUPS)}")
        existing = self._plugins[group].get(name)
        if existing is not None:
            raise PluginError(
                f"two plug-ins are named {name!r} in {group}: {existing.origin}, and {origin}; rename one of them"
            )
        _check(group, name, obj, origin)
        plugin = self._plugins[group][name] = Plugin(group, name, obj, origin)
        return plugin

    def names(self, group: str) -> list[str]:
        return sorted(self._plugins[group])

    def get(self, group: str, name: str) -> Plugin | None:
        return self._plugins[group].get(name)

    def all(self, group: str) -> list[Plugin]:
        return [self._plugins[group][n] for n in self.names(group)]
