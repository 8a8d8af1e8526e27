"""``eaauvs new``: each scaffold installs into a fresh virtual environment and passes its own tests there."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest
from conftest import run_cli
from plugin_venv import make_venv

import eaauvs

KINDS = {"agent": ("ripple-gauge", "agents", "agent.py"), "behaviour": ("dive-and-hold", "behaviours", "behaviour.py"),
         "vehicle": ("heave-float", "vehicles", "vehicle.py")}


def imports_of(path: Path) -> set[str]:
    """The modules a Python file imports from, and the names it takes from ``eaauvs``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            if node.module == "eaauvs":
                out |= {f"eaauvs:{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return out


@pytest.mark.mission
@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize("kind", KINDS)
def test_a_scaffold_installs_into_a_fresh_environment_and_passes_its_own_tests(tmp_path, kind):
    name, group, source = KINDS[kind]
    module = name.replace("-", "_")
    package = tmp_path / "pkg"
    proc = run_cli("new", kind, name, "--dir", str(package))
    assert proc.returncode == 0, proc.stderr
    files = {str(p.relative_to(package)) for p in package.rglob("*") if p.is_file()}
    assert files == {"pyproject.toml", "README.md", f"missions/{name}.yaml", f"src/{module}/__init__.py",
                     f"src/{module}/{source}", "tests/conftest.py", f"tests/test_{module}.py"}
    assert all(f"  {f}" in proc.stdout.splitlines() for f in files)
    pyproject = (package / "pyproject.toml").read_text()
    assert f'[project.entry-points."eaauvs.{group}"]\n{name} = "{module}:' in pyproject
    used = imports_of(package / "src" / module / source)
    assert not any(m.startswith("eaauvs.") for m in used), "a scaffold imports only eaauvs's public names"
    assert {m.split(":")[1] for m in used if m.startswith("eaauvs:")} <= set(eaauvs.__all__)

    venv = make_venv(tmp_path / "venv")
    venv.install(package)
    listed = venv.run("-m", "eaauvs", "agents", "--json", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    plugin = json.loads(listed.stdout)[group][name]
    assert f"distribution 'eaauvs-{name} 0.1.0'" in plugin["origin"]
    text = venv.run("-m", "eaauvs", "agents", cwd=tmp_path)
    assert any(line.startswith(f"  {name}") for line in text.stdout.splitlines()), text.stdout
    tests = venv.run("-m", "pytest", "-q", "-p", "no:cacheprovider", cwd=package)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert " passed" in tests.stdout and "failed" not in tests.stdout and "skipped" not in tests.stdout


def test_scaffold_templates_are_package_data():
    import tomllib
    from fnmatch import fnmatch

    from conftest import REPO

    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    templates = REPO / "eaauvs" / "scaffold" / "templates"
    patterns = data["eaauvs._scaffold"]
    for path in templates.rglob("*"):
        if path.is_file():
            rel = path.relative_to(templates.parent)
            assert any(fnmatch(rel.as_posix(), p) for p in patterns), f"{rel} is not shipped: add it to package-data"


@pytest.mark.parametrize(("args", "sentence"), [
    (("agent", "Fouling Detector"), "'Fouling Detector' cannot name a plug-in: use lower-case letters and digits"),
    (("agent", "9lives"), "'9lives' cannot name a plug-in"),
    (("behaviour", "dive--deep"), "'dive--deep' cannot name a plug-in"),
    (("vehicle", "class"), "'class' cannot name a plug-in: its package would be 'class', a Python keyword"),
    (("agent", "json"), "'json' cannot name a plug-in: its package 'json' would clash with the module of that name"),
    (("agent", "counter"), "a plug-in named 'counter' is already registered in eaauvs.agents (entry point "
                           "'counter = agents.counter:CounterAgent' of distribution 'eaauvs 0.1.0'); choose another"),
    (("behaviour", "waypoints"), "a plug-in named 'waypoints' is already registered in eaauvs.behaviours"),
])
def test_a_bad_name_is_refused_with_a_sentence(tmp_path, args, sentence):
    proc = run_cli("new", *args, "--dir", str(tmp_path / "pkg"))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert sentence in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "pkg").exists()


def test_an_existing_directory_is_refused_and_left_alone(tmp_path):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine")
    proc = run_cli("new", "agent", "ripple-gauge", "--dir", str(taken))
    assert proc.returncode == 2 and f"{taken} already exists and is not empty; give another --dir" in proc.stderr
    assert [p.name for p in taken.iterdir()] == ["notes.txt"]
    default = run_cli("new", "agent", "ripple-gauge", cwd=tmp_path)  # ./NAME by default
    assert default.returncode == 0, default.stderr
    assert (tmp_path / "ripple-gauge" / "src" / "ripple_gauge" / "agent.py").is_file()
    again = run_cli("new", "agent", "ripple-gauge", cwd=tmp_path)
    assert again.returncode == 2 and "ripple-gauge already exists and is not empty" in again.stderr
    unknown = run_cli("new", "sensor", "sonar-x", cwd=tmp_path)
    assert unknown.returncode == 2 and "invalid choice: 'sensor'" in unknown.stderr
