"""The mission file's JSON Schema (Draft 2020-12), for editors and for any JSON Schema validator.

:func:`mission_schema` starts from the mission model (:class:`eaauvs._mission.Mission`) and completes it
with the installed plug-ins, so that the schema takes what ``eaauvs validate`` takes:

- ``vehicle``, each of ``agents`` and each behaviour of a plan task (``plan.tasks``,
  ``plan.contingencies[].task``, or ``plan`` given as a list of tasks) is a discriminated union on
  ``type``: ``type`` is one of the plug-ins of its group, and for each plug-in an ``if``/``then`` on
  ``type`` applies its variant, whose ``params`` is that plug-in's Params model, closed
  (``additionalProperties: false``) as the loader is. (``if``/``then`` rather than ``oneOf``: a
  validator then reports the misspelt parameter itself, not "valid under none of the variants".)
- a simulated vehicle's ``params.sensors`` names its own sensors, each with its sensor's parameters, and
  its ``faults`` name those sensors, with the fault types each one takes;
- ``safety`` is the safety envelope's Params model, shorthands included (``max_depth: 30``,
  ``leak: true``).

What a JSON Schema cannot say is left to the loader: rules across fields (a fault's ``end`` after its
``start``, unique agent and behaviour names, ``until.completed`` naming a behaviour of its task, an
``on_failure`` naming a contingency, the limits in both ``safety`` and a ``safety-envelope`` agent, a
fault on a sensor the mission disables), the files the network section names, and the preflight checks
(:mod:`eaauvs.preflight`). The loader also takes a number written as a string (``"5"``), which the
schema, like an editor, does not.
"""

from __future__ import annotations

import copy
from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from ._mission import DECISION_AGENT, SAFETY_AGENT, Mission
from ._registry import Plugin, Registry

__all__ = ["DRAFT", "mission_schema"]

DRAFT = "https://json-schema.org/draft/2020-12/schema"
REF = "#/$defs/{model}"
SPECS = {"vehicles": "VehicleSpec", "agents": "AgentSpec", "behaviours": "BehaviourSpec"}
WHAT = {"vehicles": "vehicle", "agents": "agent", "behaviours": "behaviour"}


def _sensors(plugin: Plugin) -> list[Any]:
    """The sensor models of a simulated vehicle with its default parameters ([] for any other vehicle)."""
    cls = plugin.obj
    if not callable(getattr(cls, "sensor_models", None)) or plugin.params_model is None:
        return []
    try:
        probe = object.__new__(cls)
        probe.params = plugin.params_model()
        return list(probe.sensor_models())
    except Exception:  # a vehicle whose sensors depend on required parameters: its sensors stay open
        return []


def _required(model: type[BaseModel] | None) -> bool:
    return model is not None and any(f.is_required() for f in model.model_fields.values())


def mission_schema(registry: Registry) -> dict[str, Any]:
    """The JSON Schema of a mission file with the plug-ins of ``registry``."""
    plugins = {group: registry.all(group) for group in SPECS}
    sensors = {p.name: _sensors(p) for p in plugins["vehicles"]}
    models: list[type[BaseModel]] = [Mission]
    for group in SPECS:
        models += [p.params_model for p in plugins[group] if p.params_model is not None]
    models += [type(s.params) for ss in sensors.values() for s in ss]
    safety = registry.get("agents", SAFETY_AGENT)
    unique = list(dict.fromkeys(models))
    refs, top = models_json_schema([(m, "validation") for m in unique], ref_template=REF)
    defs: dict[str, Any] = top["$defs"]

    def ref(model: type[BaseModel] | None) -> dict[str, Any]:
        return dict(refs[(model, "validation")]) if model is not None else {"type": "object", "maxProperties": 0}

    for group, spec in SPECS.items():
        base = defs[spec]
        variants = []
        for p in plugins[group]:
            name = f"{WHAT[group]}.{p.name}"
            v = copy.deepcopy(base)
            v["title"] = f"{WHAT[group]} {p.name}"
            v["description"] = p.summary() or base.get("description", "")
            v["properties"]["type"] = {"const": p.name, "description": f"a plug-in of eaauvs.{group}"}
            v["properties"]["params"] = {**ref(p.params_model), "description": f"the parameters of {p.name}"}
            if _required(p.params_model):
                v["required"] = sorted(set(v.get("required", [])) | {"params"})
            if group == "vehicles" and sensors[p.name]:
                _vehicle_sensors(v, sensors[p.name], refs)
            defs[name] = v
            variants.append({"if": {"properties": {"type": {"const": p.name}}, "required": ["type"]},
                             "then": {"$ref": REF.format(model=name)}})
        names = [p.name for p in plugins[group]]
        if not names:
            defs[spec] = {"title": spec, "description": f"no {group} are installed", "not": {}}
            continue
        defs[spec] = {
            "title": spec, "description": base.get("description", "") + f" One of the installed {group}, "
            "chosen by 'type'.".lstrip(),
            "type": "object", "required": ["type"],
            "properties": {"type": {"enum": names, "description": f"a plug-in of eaauvs.{group}"}},
            "allOf": variants,
        }
    mission = defs.pop("Mission")
    props = mission["properties"]
    safety_schema = ({"anyOf": [ref(safety.params_model), {"type": "null"}]} if safety is not None
                     else {"type": "null"})
    props["safety"] = {**safety_schema, "default": None, "description": props["safety"].get("description", "")}
    if registry.get("agents", DECISION_AGENT) is None:
        props["plan"] = {"anyOf": [{"type": "array", "maxItems": 0},
                                   {"type": "object", "additionalProperties": False, "maxProperties": 0}],
                         "description": f"no {DECISION_AGENT!r} agent is installed to execute a plan"}
    mission.pop("title", None)
    return {"$schema": DRAFT, "title": "EAAUVS mission", **mission, "$defs": dict(sorted(defs.items()))}


def _vehicle_sensors(variant: dict[str, Any], sensors: list[Any], refs: dict[Any, Any]) -> None:
    """Close a simulated vehicle's ``params.sensors`` over its sensors and its ``faults`` over their names."""
    params_ref = variant["properties"]["params"]
    overrides = {
        "type": "object", "additionalProperties": False,
        "description": "per-sensor overrides of this vehicle's sensors",
        "properties": {s.name: {**refs[(type(s.params), "validation")],
                                "description": f"overrides of the {s.name!r} sensor's parameters"} for s in sensors},
    }
    variant["properties"]["params"] = {"allOf": [params_ref, {"properties": {"sensors": overrides}}],
                                       "description": params_ref.get("description", "")}
    names = [s.name for s in sensors]
    every = sorted({k for s in sensors for k in s.fault_types})
    by_sensor: list[dict[str, Any]] = [{"properties": {"sensor": {"enum": names}}}]
    for s in sensors:
        kinds = sorted(s.fault_types)
        if kinds != every:
            by_sensor.append({"if": {"properties": {"sensor": {"const": s.name}}, "required": ["sensor"]},
                              "then": {"properties": {"type": {"enum": kinds}}}})
    faults = variant["properties"]["faults"]
    faults["items"] = {"allOf": [faults["items"], *by_sensor]}
