"""Built-in plug-ins use the public API only: what they import from ``eaauvs`` is ``eaauvs`` itself or one
of the public submodules, and from those only their public names (``__all__``), so a plug-in written
outside the project can do everything they do.

The built-in agents and behaviours import nothing of ``vehicles``; the built-in vehicles (the package
``vehicles``: plants, force contributors, sensors) are one plug-in package, whose modules may import each
other, and nothing of ``agents``.

The check reads each module's import statements (its abstract syntax tree), top level and inside
functions alike."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PUBLIC = {"eaauvs", "eaauvs.preflight", "eaauvs.testing", "eaauvs.operator_messages", "eaauvs.commands",
          "eaauvs.kinematics", "eaauvs.physics"}
#: importable from ``eaauvs`` without being public: the benchmark message of the benchmark agent (agents/counter.py)
NOT_PUBLIC_BUT_ALLOWED = {"Counter"}
#: the built-in plug-ins held to the rule: packages (with their subpackages), and single modules
CHECKED = ["agents", "agents/perception", "agents/action", "agents/behaviours", "agents/safety", "vehicles"]
CHECKED_MODULES: list[str] = []  # every module of agents/ is in a checked package


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, module) of each absolute import: ``from M import ...`` gives M, ``import M`` gives M."""
    return [(line, module) for line, module, _ in imported_names(path)]


def imported_names(path: Path) -> list[tuple[int, str, tuple[str, ...]]]:
    """(line, module, the names imported from it) of each absolute import; ``import M`` imports no name."""
    out: list[tuple[int, str, tuple[str, ...]]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module, tuple(a.name for a in node.names)))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name, ()) for a in node.names]
    return sorted(out)


def public_names(module: str) -> set[str] | None:
    """The names a public module exports (its ``__all__``, and its public submodules), or None if it lists none."""
    names = getattr(importlib.import_module(module), "__all__", None)
    if names is None:
        return None
    return set(names) | {m.removeprefix(module + ".") for m in PUBLIC if m.rpartition(".")[0] == module}


def wrong_imports(path: Path, package: str | None) -> list[str]:
    """The imports of the module at ``path``, a built-in plug-in of ``package`` (``agents`` or ``vehicles``;
    None for a plug-in outside the project), that a plug-in outside the project could not make: an internal
    eaauvs module, a name an eaauvs module does not export, or a built-in package other than its own."""
    others = {"agents", "vehicles"} - {package}
    wrong = []
    for line, module, names in imported_names(path):
        where = f"{path}:{line}: "
        if module.split(".")[0] in others:
            wrong.append(where + f"{module} (the built-in {module.split('.')[0]}: not a public API)")
        elif module.split(".")[0] == "eaauvs" and module not in PUBLIC:
            wrong.append(where + f"{module} (internal)")
        elif module in PUBLIC:
            public = public_names(module)
            hidden = [n for n in names if public is not None and n not in public | NOT_PUBLIC_BUT_ALLOWED]
            if hidden:
                wrong.append(where + f"{', '.join(hidden)} from {module} (not in its __all__)")
    return wrong


MODULES = sorted({p for d in CHECKED for p in (REPO / d).rglob("*.py")} | {REPO / m for m in CHECKED_MODULES})


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(REPO)))
def test_a_built_in_plug_in_imports_only_the_public_api(path):
    rel = path.relative_to(REPO)
    wrong = wrong_imports(rel, rel.parts[0])
    assert not wrong, "imports a plug-in could not make (use the names eaauvs exports):\n" + "\n".join(wrong)


def test_the_check_finds_an_internal_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from eaauvs._messages import make_truth\n\ndef f():\n    from vehicles.environment import G\n")
    assert [m for _, m in imports_of(bad)] == ["eaauvs._messages", "vehicles.environment"]
    assert [w.split(": ", 1)[1] for w in wrong_imports(bad, "agents")] == [
        "eaauvs._messages (internal)", "vehicles.environment (the built-in vehicles: not a public API)"]


def test_the_check_finds_a_vehicle_that_imports_the_framework_s_internals(tmp_path):
    """A vehicle may import its own package's modules, the public names of eaauvs and its public submodules;
    nothing else of eaauvs, no name eaauvs does not export, and no agent."""
    vehicle = tmp_path / "vehicle.py"
    vehicle.write_text("from eaauvs import Plant, Sensor, make_imu_sample\n"
                       "from eaauvs.kinematics import quat_to_rotation\n"
                       "from vehicles.forces import Damping\n"
                       "from .sensors import Imu\n")
    assert wrong_imports(vehicle, "vehicles") == []
    vehicle.write_text("from eaauvs._sensor_messages import make_imu_sample\n"
                       "from eaauvs._sensor import Sensor\n"
                       "from eaauvs import Plant, _MODULES\n"
                       "from eaauvs.kinematics import _cross\n"
                       "import eaauvs._plant\n"
                       "from agents.perception.depth import DepthFromPressure\n")
    assert [w.split(": ", 1)[1] for w in wrong_imports(vehicle, "vehicles")] == [
        "eaauvs._sensor_messages (internal)", "eaauvs._sensor (internal)", "_MODULES from eaauvs (not in its __all__)",
        "_cross from eaauvs.kinematics (not in its __all__)", "eaauvs._plant (internal)",
        "agents.perception.depth (the built-in agents: not a public API)"]


def test_every_built_in_vehicle_module_is_checked():
    import tomllib

    entry_points = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"]["eaauvs.vehicles"]
    checked = {".".join(p.relative_to(REPO).with_suffix("").parts) for p in MODULES}
    targets = {v.split(":")[0] for v in entry_points.values()}
    assert {"vehicles.torpedo", "vehicles.remus100", "vehicles.searazor", "vehicles.openrov"} <= targets <= checked
    assert {"vehicles.forces.fins", "vehicles.sensors.imu", "vehicles.sensors.camera"} <= checked


def test_the_checked_packages_hold_the_built_in_perception_action_and_behaviour_plug_ins():
    import tomllib

    entry_points = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"]
    targets = {v.split(":")[0] for group in ("eaauvs.agents", "eaauvs.behaviours") for v in entry_points[group].values()}
    parts = [p.relative_to(REPO).with_suffix("").parts for p in MODULES]
    checked = {".".join(q[:-1] if q[-1] == "__init__" else q) for q in parts}
    assert targets and targets <= checked, sorted(targets - checked)


def test_the_vehicle_of_docs_plugins_md_needs_only_the_public_api_and_runs_its_mission(tmp_path):
    """The "Writing a vehicle" example: a plant, two force contributors and a sensor, built on eaauvs alone; its
    mission holds depth on the built-in agents, and the bias fault on its gauge moves the vehicle as it must."""
    import asyncio
    import re
    import types

    import yaml

    from eaauvs import Mission, Registry, Runtime

    text = (REPO / "docs" / "plugins.md").read_text().split("\n## Writing a vehicle\n", 1)[1].split("\n## ", 1)[0]
    code = "\n".join(re.findall(r"```python\n(.*?)```", text, flags=re.S))
    (tmp_path / "puck.py").write_text(code)
    assert wrong_imports(tmp_path / "puck.py", "vehicles") == []
    assert {m for _, m in imports_of(tmp_path / "puck.py")} == {"numpy", "pydantic", "eaauvs"}
    mod = types.ModuleType("puck")
    exec(compile(code, "docs/plugins.md", "exec", dont_inherit=True), mod.__dict__)  # noqa: S102 - as written
    registry = Registry.from_entry_points()
    registry.register("vehicles", "puck", mod.Puck)
    mission = yaml.safe_load(next(b for b in re.findall(r"```yaml\n(.*?)```", text, flags=re.S)
                                  if b.startswith("name: puck-example")))
    result = asyncio.run(Runtime(Mission.model_validate(mission), registry).run())
    assert result.status == "succeeded", (result.reasons, result.criteria)
    assert len(result.criteria) == 3 and all(c.passed for c in result.criteria), result.criteria
    # the base's checks hold for it too: a fault the gauge does not take is refused before anything runs
    problems = mod.Puck.check_mission({}, [{"sensor": "pressure", "type": "dark", "start": 1.0}])
    assert [text for _, text in problems] == [
        "a 'dark' fault applies to a camera's lights, not to the 'pressure' sensor; this one takes: bias, delay, "
        "drift, dropout, noise_burst, spike, stuck"]


@pytest.mark.parametrize("kind", ["agent", "behaviour", "vehicle"])
def test_a_scaffold_s_code_imports_only_the_public_api(tmp_path, kind):
    """What ``eaauvs new KIND`` writes is held to the rule of the built-ins (tests/test_scaffold.py installs and
    runs it)."""
    from eaauvs._scaffold import create

    scaffold, written = create(kind, "public-api-probe", tmp_path / kind)
    sources = [scaffold.directory / rel for rel in written if rel.parts[0] == "src" and rel.suffix == ".py"]
    assert len(sources) >= 2
    wrong = [w for path in sources for w in wrong_imports(path, None)]
    assert not wrong, "\n".join(wrong)
    assert any(m == "eaauvs" for path in sources for _, m in imports_of(path))
