"""The sensors the diagnostic agent watches, as each sensor declares itself.

Each sensor class declares, next to its model, a ``diagnostics`` class
attribute: per sensor name (a class may stand for several sensors: the
altimeter ``sonar`` and the obstacle sonar ``sonar_forward`` are one
``Sonar``), a mapping with

- ``sample``: the message model it publishes on ``sensor/<name>``;
- ``policy``: the check policy of its raw samples (the fields of
  :class:`~agents.diagnostic.params.StreamPolicy`: the value checked for
  stuck and spike, the spike gate's floor, ...);
- ``produces``: the representation kinds its faults show in (each a kind,
  or kind/source for one source), which its alarms invalidate;
- ``role`` (optional): what its samples feed besides their own stream
  checks: ``pressure`` (the raw pressure's spike gate near the surface),
  ``imu`` and ``dvl`` (the physics cross checks), ``camera`` (the lighting
  and motion checks), ``leak``, ``housing_pressure``, ``battery`` (dangers).
  A sensor without a role is watched on its own (timeout, stuck, spike).

The diagnostic agent dispatches on these declarations by sensor name (the
last part of the sample's key), never on the message type, so two sensors of
one model are two streams and a new sensor needs no edit to the agent: its
class's declaration is found among the subclasses of :class:`eaauvs.Sensor`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from eaauvs import Message, PluginError, Registry, Sensor

__all__ = ["SensorDeclaration", "ROLES", "declarations", "DECLARED", "SENSOR_ORDER", "SENSOR_MODELS", "PRODUCES",
           "SENSOR_ROLES"]

ROLES = frozenset({"pressure", "imu", "dvl", "camera", "leak", "housing_pressure", "battery"})


@dataclass(frozen=True)
class SensorDeclaration:
    """What one sensor declares to the diagnostic agent (see the module's docstring)."""

    name: str
    sample: type[Message]
    policy: dict[str, Any]
    produces: tuple[str, ...]
    role: str | None
    declared_by: str  # the class, for the error that names it


def _subclasses(cls: type) -> list[type]:
    out, todo = [], list(cls.__subclasses__())
    while todo:
        c = todo.pop(0)
        out.append(c)
        todo.extend(c.__subclasses__())
    return out


_vehicles_loaded = False


def _load_vehicle_plugins() -> None:
    """Import every installed vehicle plug-in once, so that its sensor classes declare themselves. A vehicle
    that cannot load is left out here; the mission that names it is refused with its sentence elsewhere."""
    global _vehicles_loaded
    if _vehicles_loaded:
        return
    _vehicles_loaded = True
    try:
        registry = Registry.from_entry_points()
    except PluginError:
        return
    for name in registry.names("vehicles"):
        try:
            registry.get("vehicles", name)
        except PluginError:
            continue


def declarations() -> dict[str, SensorDeclaration]:
    """Every declared sensor, by name: those of the installed vehicle plug-ins (loaded through their entry
    points, as a plug-in's would be) and any other subclass of :class:`eaauvs.Sensor` imported so far. Two
    classes declaring one name is an error, naming both."""
    _load_vehicle_plugins()
    out: dict[str, SensorDeclaration] = {}
    for cls in _subclasses(Sensor):
        declared = cls.__dict__.get("diagnostics")
        if not declared:
            continue
        where = f"{cls.__module__}.{cls.__qualname__}"
        for name, d in declared.items():
            problems = [k for k in ("sample", "policy", "produces") if k not in d]
            role = d.get("role")
            if problems or (role is not None and role not in ROLES):
                what = f"lacks {', '.join(problems)}" if problems else \
                    f"has role {role!r}; known: {', '.join(sorted(ROLES))}"
                raise TypeError(f"sensor {name!r}'s diagnostic declaration in {where} {what}")
            if name in out and out[name].declared_by != where:
                raise TypeError(f"sensor {name!r} is declared twice: by {out[name].declared_by} and by {where}")
            out[name] = SensorDeclaration(name, d["sample"], dict(d["policy"]), tuple(d["produces"]), role, where)
    return out


# The raw sensors, as each declares itself next to its model: the sample model on sensor/<name>, the policy of
# its raw samples (params.SENSOR_POLICIES), the representations its faults show in, its role. The built-ins
# come first, in the order their alarms have always been made; a sensor declared elsewhere follows.
DECLARED = declarations()
_BUILT_IN_ORDER = ("pressure", "imu", "dvl", "sonar", "encoders", "battery", "leak", "internal_pressure", "camera",
                   "sonar_forward", "ins")
SENSOR_ORDER = [n for n in _BUILT_IN_ORDER if n in DECLARED] + sorted(n for n in DECLARED if n not in _BUILT_IN_ORDER)
SENSOR_MODELS: dict[str, type[Message]] = {n: DECLARED[n].sample for n in SENSOR_ORDER}
PRODUCES: dict[str, list[str]] = {n: list(DECLARED[n].produces) for n in SENSOR_ORDER if DECLARED[n].produces}
SENSOR_ROLES: dict[str, str] = {n: DECLARED[n].role for n in SENSOR_ORDER  # type: ignore[misc]
                                if DECLARED[n].role is not None}
