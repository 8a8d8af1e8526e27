"""Building a mission in code: a validated :class:`~eaauvs._mission.Mission` without writing YAML.

:func:`mission` takes the sections a test cares about as keyword arguments, fills in the rest, and
checks the whole tree as :func:`~eaauvs._mission.load_mission` checks a file: the model tree, each
plug-in's parameters against its own model, the plan's behaviours, the preflight. A problem raises
:class:`~eaauvs._errors.MissionError` whose lines name the field (``agents[1].params.target: ...``).
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pydantic
import yaml

from .._agent import Vehicle
from .._behaviour import Behaviour
from .._errors import MissionError
from .._mission import FaultSpec, Mission, load_mission
from .._registry import GROUPS, Registry

__all__ = ["mission", "agent", "task", "behaviour", "fault", "with_faults", "registry_with", "to_yaml",
           "write_mission", "load", "TEST_LISTEN"]

TEST_LISTEN = "tcp/127.0.0.1:0"  # loopback, a free port chosen when the session opens

_DEFAULT_REGISTRY: Registry | None = None


def _installed() -> Registry:
    global _DEFAULT_REGISTRY
    if _DEFAULT_REGISTRY is None:
        _DEFAULT_REGISTRY = Registry.from_entry_points()
    return _DEFAULT_REGISTRY


def registry_with(plugins: Mapping[str, type] | None = None, base: Registry | None = None) -> Registry:
    """The installed plug-ins (or ``base``'s) and ``plugins``: name -> class, each registered in the group its
    class belongs to (a :class:`~eaauvs.Vehicle`, a :class:`~eaauvs._behaviour.Behaviour`, else an agent).

    Registration checks them as an entry point is checked: a bad plug-in raises
    :class:`~eaauvs._errors.PluginError` naming it; a name already taken is an error, never an override.
    """
    base = base if base is not None else _installed()
    if not plugins:
        return base
    out = Registry()
    for group in GROUPS:
        for p in base.all(group):
            out.register(group, p.name, p.obj, p.origin)
    for name, cls in plugins.items():
        group = ("vehicles" if isinstance(cls, type) and issubclass(cls, Vehicle) else
                 "behaviours" if isinstance(cls, type) and issubclass(cls, Behaviour) else "agents")
        out.register(group, name, cls, f"registered by the test ({getattr(cls, '__module__', '?')})")
    return out


def agent(type: str, *, name: str | None = None, loop: str | None = None, rate_hz: float | None = None,
          on_crash: str | None = None, **params: Any) -> dict[str, Any]:
    """An entry of ``agents``: ``agent("depth-hold", target=5.0)``."""
    spec: dict[str, Any] = {"type": type}
    for key, value in (("name", name), ("loop", loop), ("rate_hz", rate_hz), ("on_crash", on_crash)):
        if value is not None:
            spec[key] = value
    if params:
        spec["params"] = params
    return spec


def behaviour(type: str, *, name: str | None = None, group: str | None = None, priority: int | None = None,
              **params: Any) -> dict[str, Any]:
    """A behaviour of a task: ``behaviour("hold-depth", depth=5.0)``."""
    spec: dict[str, Any] = {"type": type}
    for key, value in (("name", name), ("group", group), ("priority", priority)):
        if value is not None:
            spec[key] = value
    if params:
        spec["params"] = params
    return spec


def task(name: str, *behaviours: str | Mapping[str, Any], until: float | Iterable[str] | Mapping[str, Any] | None = None,
         on_failure: str | None = None) -> dict[str, Any]:
    """A task of the plan: ``task("dive", behaviour("hold-depth", depth=5.0), until=30)``.

    ``until``: a time in s, the names of behaviours that must complete, or the mapping itself.
    """
    spec: dict[str, Any] = {"name": name, "behaviours": [{"type": b} if isinstance(b, str) else dict(b)
                                                         for b in behaviours]}
    if isinstance(until, (int, float)):
        spec["until"] = {"time": float(until)}
    elif isinstance(until, Mapping):
        spec["until"] = dict(until)
    elif until is not None:
        spec["until"] = {"completed": list(until)}
    if on_failure is not None:
        spec["on_failure"] = on_failure
    return spec


def fault(sensor: str, type: str, start: float, end: float | None = None, *, magnitude: float = 0.0,
          channel: str | None = None) -> FaultSpec:
    """A sensor fault for the plant to inject (``vehicle.faults``), checked now: ``fault("pressure", "stuck", 10)``.

    Types: stuck, dropout, bias, drift, spike, noise_burst, delay, dark; ``magnitude`` in the sensor's units
    (drift: per s; delay: s); ``channel`` one field of the sample (``angular_rate[2]``).
    """
    try:
        return FaultSpec(sensor=sensor, type=type, start=start, end=end, magnitude=magnitude,  # type: ignore[arg-type]
                         channel=channel)
    except pydantic.ValidationError as exc:
        what = "; ".join(f"{'.'.join(str(p) for p in e['loc']) or 'fault'}: {e['msg']}" for e in exc.errors())
        raise ValueError(f"fault({sensor!r}, {type!r}, {start!r}): {what}") from None


def _plain(value: Any) -> Any:
    if isinstance(value, pydantic.BaseModel):
        return value.model_dump(mode="json", by_alias=True, exclude_defaults=True)
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def mission(vehicle: str = "openrov", *, name: str = "test", until: float = 30.0, agents: Iterable[Any] = (),
            plan: Any = None, faults: Iterable[FaultSpec | Mapping[str, Any]] = (), seed: int = 0,
            vehicle_name: str = "auv1", vehicle_params: Mapping[str, Any] | None = None,
            rate_hz: float | None = None, environment: Mapping[str, Any] | None = None,
            clock: Mapping[str, Any] | None = None, safety: Mapping[str, Any] | None = None,
            success: Iterable[Mapping[str, Any]] = (), registry: Registry | None = None,
            plugins: Mapping[str, type] | None = None, **sections: Any) -> Mission:
    """A mission, checked as a file is: ``mission(vehicle="openrov", until=30, agents=["depth-from-pressure",
    agent("depth-hold", target=5.0)], faults=[fault("pressure", "stuck", 10)])``.

    ``agents`` holds plug-in names, :func:`agent` entries, mappings or :class:`~eaauvs._mission.AgentSpec`;
    ``plan`` a list of :func:`task` entries or a mapping with ``tasks`` and ``contingencies``;
    ``environment``, ``clock``, ``safety`` and any other section (``network``, ``preflight``,
    ``description``) are the mission file's own. ``plugins`` (name -> class) are checked with the installed
    ones, so a test's own agent can be named in ``agents``.
    """
    tree: dict[str, Any] = {"name": name, **_plain(sections)}
    v: dict[str, Any] = {"type": vehicle, "name": vehicle_name}
    if rate_hz is not None:
        v["rate_hz"] = rate_hz
    if vehicle_params:
        v["params"] = _plain(vehicle_params)
    if faults:
        v["faults"] = [_plain(f) for f in faults]
    tree["vehicle"] = v
    tree["environment"] = {"seed": seed, **_plain(environment or {})}
    tree["clock"] = {"until": until, **_plain(clock or {})}
    tree["agents"] = [{"type": a} if isinstance(a, str) else _plain(a) for a in agents]
    if plan is not None:
        tree["plan"] = _plain(plan)
    if safety is not None:
        tree["safety"] = _plain(safety)
    if success:
        tree["success"] = [_plain(c) for c in success]
    tree.setdefault("network", {"listen": [TEST_LISTEN]})
    return load(tree, registry_with(plugins, registry))


def with_faults(m: Mission, *faults: FaultSpec | Mapping[str, Any]) -> Mission:
    """``m`` with ``faults`` added to its vehicle's."""
    specs = [f if isinstance(f, FaultSpec) else FaultSpec.model_validate(f) for f in faults]
    return m.model_copy(update={"vehicle": m.vehicle.model_copy(update={"faults": [*m.vehicle.faults, *specs]})})


def to_yaml(m: Mission | Mapping[str, Any]) -> str:
    """The mission file of ``m`` (only what differs from the defaults)."""
    tree = _plain(m)
    return yaml.safe_dump(tree, sort_keys=False, default_flow_style=None, width=120)


def write_mission(m: Mission | Mapping[str, Any], path: Path | str) -> Path:
    """Write ``m`` as a mission file at ``path`` (for ``eaauvs run``, ``eaauvs replay --agents``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_yaml(m))
    return path


def load(source: Mission | Mapping[str, Any] | Path | str, registry: Registry | None = None,
         directory: Path | None = None) -> Mission:
    """A mission from a :class:`Mission`, a mapping (the file's tree) or a mission file, checked as
    :func:`~eaauvs._mission.load_mission` checks a file. A mapping or a Mission is written as YAML to
    ``directory`` (kept, for the reader of a failure) or to a temporary one (the problems then name fields
    only)."""
    registry = registry if registry is not None else _installed()
    if isinstance(source, (str, Path)):
        return load_mission(Path(source), registry)
    tree = _plain(source)
    name = tree.get("name") if isinstance(tree.get("name"), str) else "mission"
    # the paths of a mission made in code are a program's: from the current directory, not the file's
    if directory is not None:
        path = write_mission(tree, Path(directory) / f"{name}.yaml")
        return load_mission(path, registry, paths_from=Path())
    with tempfile.TemporaryDirectory(prefix="eaauvs-mission-") as tmp:
        path = write_mission(tree, Path(tmp) / f"{name}.yaml")
        try:
            return load_mission(path, registry, paths_from=Path())
        except MissionError as exc:
            raise MissionError([_unplaced(line, str(path)) for line in exc.problems]) from None


def _unplaced(problem: str, path: str) -> str:
    """``path:3:5: agents[0].params.x: ...`` -> ``agents[0].params.x: ...`` (the file was generated)."""
    if not problem.startswith(path + ":"):
        return problem
    parts = problem[len(path) + 1:].split(":", 2)
    return parts[2].lstrip() if len(parts) == 3 and parts[0].isdigit() and parts[1].isdigit() else problem
