"""``eaauvs schema``: one JSON Schema that takes what the loader takes and refuses what it refuses.

The schema is checked with an independent validator (``jsonschema``, Draft 2020-12): every shipped mission
and every mission example of the README is valid under it, and a misspelt parameter, section or field is
flagged by the schema and by the loader alike, at the same place.
"""

from __future__ import annotations

import ast
import json
import re
from typing import Any

import pytest
import yaml
from jsonschema import Draft202012Validator

from eaauvs import MissionError
from eaauvs._mission import load_mission
from eaauvs._schema import DRAFT, mission_schema

from conftest import MISSIONS, REPO, run_cli

README = (REPO / "README.md").read_text()
MINIMAL = {"name": "example", "vehicle": {"type": "openrov"}}


@pytest.fixture(scope="module")
def schema() -> dict[str, Any]:
    proc = run_cli("schema")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def validator(schema) -> Draft202012Validator:
    return Draft202012Validator(schema)


def every_error(errors) -> list[tuple[list[Any], str]]:
    """(path, message) of each error and of each error inside a union's branches."""
    out = []
    for e in errors:
        out.append((list(e.absolute_path), e.message))
        out += every_error(e.context or [])
    return out


def test_the_schema_is_valid_draft_2020_12(schema):
    assert schema["$schema"] == DRAFT == "https://json-schema.org/draft/2020-12/schema"
    Draft202012Validator.check_schema(schema)
    assert schema["title"] == "EAAUVS mission" and schema["additionalProperties"] is False


def test_every_plug_in_is_a_variant_with_its_own_parameters(schema, registry):
    defs = schema["$defs"]
    for group, spec, what in (("vehicles", "VehicleSpec", "vehicle"), ("agents", "AgentSpec", "agent"),
                              ("behaviours", "BehaviourSpec", "behaviour")):
        assert defs[spec]["properties"]["type"]["enum"] == registry.names(group)
        for plugin in registry.all(group):
            variant = defs[f"{what}.{plugin.name}"]
            assert variant["properties"]["type"] == {"const": plugin.name, "description": f"a plug-in of eaauvs.{group}"}
            assert variant["additionalProperties"] is False
            params = variant["properties"]["params"]
            ref = params["allOf"][0]["$ref"] if "allOf" in params else params["$ref"]
            model = defs[ref.removeprefix("#/$defs/")]
            assert model["additionalProperties"] is False
            assert set(model.get("properties", {})) == set(plugin.params_model.model_fields), plugin.name
    safety = registry.get("agents", "safety-envelope").params_model
    (ref, null) = schema["properties"]["safety"]["anyOf"]
    assert null == {"type": "null"}
    assert set(defs[ref["$ref"].removeprefix("#/$defs/")]["properties"]) == set(safety.model_fields)


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_mission_is_valid_under_the_schema(validator, registry, path):
    assert every_error(validator.iter_errors(yaml.safe_load(path.read_text()))) == []
    load_mission(path, registry)


def readme_yaml_examples() -> list[tuple[str, dict[str, Any]]]:
    """Every YAML block of the README that holds mission sections: whole missions as they are, a section
    alone (a plan, a network) inside a minimal mission."""
    out = []
    for i, block in enumerate(re.findall(r"```yaml\n(.*?)```", README, flags=re.S)):
        data = yaml.safe_load(block)
        if not isinstance(data, dict):  # the yaml-language-server comment alone
            continue
        out.append((f"yaml-{i}-{'-'.join(data)[:30]}", data if "name" in data else {**MINIMAL, **data}))
    return out


def readme_python_examples() -> list[tuple[str, str]]:
    return [(f"python-{i}", b) for i, b in enumerate(re.findall(r"```python\n(.*?)```", README, flags=re.S))
            if "Mission.model_validate(" in b]


def test_the_readme_has_the_examples_this_file_checks():
    names = [n for n, _ in readme_yaml_examples()]
    assert len(names) >= 4 and any("plan" in n for n in names) and any("network" in n for n in names)
    sketch = next(d for n, d in readme_yaml_examples() if d.get("name") == "default")
    assert sketch["plan"] == []  # the plan as a list, which the loader takes
    assert len(readme_python_examples()) == 2


@pytest.mark.parametrize("name, data", readme_yaml_examples(), ids=[n for n, _ in readme_yaml_examples()])
def test_every_readme_yaml_example_is_valid_under_the_schema(validator, name, data):
    assert every_error(validator.iter_errors(data)) == []


@pytest.mark.parametrize("name, code", readme_python_examples(), ids=[n for n, _ in readme_python_examples()])
def test_every_readme_python_mission_is_valid_under_the_schema_of_its_registry(name, code):
    """The examples register a plug-in in code: the schema of that registry takes the mission, its plan given
    as a list; the installed plug-ins' schema refuses the type it does not know."""
    tree = ast.parse(code)
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and ast.unparse(n.func) == "Mission.model_validate")
    data = ast.literal_eval(call.args[0])
    setup = code[: code.index("result = asyncio.run(")]
    namespace: dict[str, Any] = {"__name__": f"readme_{name.replace('-', '_')}"}
    exec(compile(setup, name, "exec"), namespace)
    extended = Draft202012Validator(mission_schema(namespace["registry"]))
    assert every_error(extended.iter_errors(data)) == []
    installed = Draft202012Validator(mission_schema(type(namespace["registry"]).from_entry_points()))
    assert any("is not one of" in m for _, m in every_error(installed.iter_errors(data)))


REFUSED = [
    ("depth-hold target", "agents: [{type: depth-hold, params: {taget: 5}}]",
     ["agents", 0, "params"], "'taget' was unexpected", "agents[0].params.taget: unknown field 'taget'"),
    ("top-level key", "sefety: {max_depth: 30}", [], "'sefety' was unexpected", "sefety: unknown field 'sefety'"),
    ("safety limit", "safety: {max_dept: 30}", ["safety"], "'max_dept' was unexpected",
     "safety.max_dept: unknown field 'max_dept'"),
    ("safety limit's field", "safety: {max_depth: {limt_m: 30}}", ["safety", "max_depth"], "'limt_m' was unexpected",
     "safety.max_depth.limt_m: unknown field 'limt_m'"),
    ("behaviour in a plan list", "plan: [{name: dive, behaviours: [{type: hold-depth, params: {dept: 3}}]}]",
     ["plan", 0, "behaviours", 0, "params"], "'dept' was unexpected",
     "plan[0].behaviours[0].params.dept: unknown field 'dept'"),
    ("behaviour in a contingency", "plan: {contingencies: [{name: c, events: [danger.leak], task: {name: up, "
     "behaviours: [{type: surface, params: {sped: 1}}]}}]}",
     ["plan", "contingencies", 0, "task", "behaviours", 0, "params"], "'sped' was unexpected",
     "plan.contingencies[0].task.behaviours[0].params.sped: unknown field 'sped'"),
    ("vehicle parameter", "vehicle: {type: openrov, params: {mas: 3}}", ["vehicle", "params"], "'mas' was unexpected",
     "vehicle.params.mas: unknown field 'mas'"),
    ("sensor override", "vehicle: {type: openrov, params: {sensors: {pressure: {rat_hz: 5}}}}",
     ["vehicle", "params", "sensors", "pressure"], "'rat_hz' was unexpected",
     "vehicle.params.sensors.pressure.rat_hz: unknown field 'rat_hz'"),
    ("sensor the vehicle lacks", "vehicle: {type: openrov, params: {sensors: {sonar: {}}}}",
     ["vehicle", "params", "sensors"], "'sonar' was unexpected", "vehicle.params.sensors.sonar: no sensor 'sonar'"),
    ("fault the sensor lacks", "vehicle: {type: openrov, faults: [{sensor: pressure, type: dark, start: 1}]}",
     ["vehicle", "faults", 0, "type"], "'dark' is not one of", "vehicle.faults[0].type: a 'dark' fault applies"),
    ("agent type", "agents: [{type: depth-hodl}]", ["agents", 0, "type"], "'depth-hodl' is not one of",
     "agents[0].type: unknown agent type 'depth-hodl'"),
    ("behaviour without its required parameters", "plan: [{name: go, behaviours: [{type: waypoints}]}]",
     ["plan", 0, "behaviours", 0], "'params' is a required property",
     "points: required field is missing"),
]


def mission_text(section: str) -> str:
    base = {k: v for k, v in MINIMAL.items() if not section.startswith(f"{k}:")}
    return yaml.safe_dump(base, sort_keys=False) + section + "\n"


@pytest.mark.parametrize("case, section, at, schema_says, loader_says", REFUSED, ids=[c[0] for c in REFUSED])
def test_a_misspelling_is_flagged_by_the_schema_and_by_the_loader(validator, registry, tmp_path, case, section,
                                                                   at, schema_says, loader_says):
    text = mission_text(section)
    errors = every_error(validator.iter_errors(yaml.safe_load(text)))
    assert any(path == at and schema_says in message for path, message in errors), errors
    path = tmp_path / "mission.yaml"
    path.write_text(text)
    with pytest.raises(MissionError) as refused:
        load_mission(path, registry)
    assert any(loader_says in p for p in refused.value.problems), refused.value.problems


ACCEPTED = [
    ("safety shorthands", "safety: {max_depth: 30, mission_time: 600, leak: true, battery: false}"),
    ("record as a path", "record: runs/example.mcap"),
    ("plan as a list", "plan: [{name: dive, behaviours: [{type: hold-depth, params: {depth: 3}}]}]"),
    ("sensor override", "vehicle: {type: openrov, params: {sensors: {camera: {enabled: true, rate_hz: 5}}}}"),
]


@pytest.mark.parametrize("case, section", ACCEPTED, ids=[c[0] for c in ACCEPTED])
def test_what_the_loader_takes_the_schema_takes(validator, registry, tmp_path, case, section):
    text = mission_text(section)
    assert every_error(validator.iter_errors(yaml.safe_load(text))) == []
    path = tmp_path / "mission.yaml"
    path.write_text(text)
    load_mission(path, registry)


def test_a_switch_for_a_limit_that_takes_a_number_is_refused_by_both(validator, registry, tmp_path):
    text = mission_text("safety: {max_depth: true}")
    assert every_error(validator.iter_errors(yaml.safe_load(text))) != []
    path = tmp_path / "mission.yaml"
    path.write_text(text)
    with pytest.raises(MissionError) as refused:
        load_mission(path, registry)
    assert any("safety.max_depth: expected a number or a mapping, got True" in p for p in refused.value.problems)
