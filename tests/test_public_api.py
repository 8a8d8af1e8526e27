"""Built-in plug-ins use the public API only: what they import from ``eaauvs`` is ``eaauvs`` itself or one
of the public submodules, so a plug-in written outside the project can do everything they do.

The check reads each module's import statements (its abstract syntax tree), top level and inside
functions alike."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PUBLIC = {"eaauvs", "eaauvs.preflight", "eaauvs.testing", "eaauvs.operator_messages", "eaauvs.commands"}
#: the built-in plug-ins held to the rule: packages, and single modules
CHECKED = ["agents/perception", "agents/action", "agents/behaviours"]
CHECKED_MODULES = ["agents/decision.py", "agents/interface.py", "agents/safety.py", "agents/counter.py"]


def imports_of(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return out


MODULES = sorted([p for d in CHECKED for p in (REPO / d).glob("*.py")] + [REPO / m for m in CHECKED_MODULES])


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(REPO)))
def test_a_built_in_plug_in_imports_only_the_public_api(path):
    wrong = [f"{path.relative_to(REPO)}:{line}: {module}" for line, module in imports_of(path)
             if (module.startswith("eaauvs.") and module not in PUBLIC) or module.split(".")[0] == "vehicles"]
    assert not wrong, "imports of internal modules (use the names eaauvs exports):\n" + "\n".join(wrong)


def test_the_check_finds_an_internal_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from eaauvs.messages import make_truth\n\ndef f():\n    from vehicles.environment import G\n")
    assert [m for _, m in imports_of(bad)] == ["eaauvs.messages", "vehicles.environment"]


def test_the_checked_packages_hold_the_built_in_perception_action_and_behaviour_plug_ins():
    import tomllib

    entry_points = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"]
    targets = {v.split(":")[0] for group in ("eaauvs.agents", "eaauvs.behaviours") for v in entry_points[group].values()}
    checked = {".".join(p.relative_to(REPO).with_suffix("").parts) for p in MODULES}
    in_checked_packages = {t for t in targets if t.rsplit(".", 1)[0].replace(".", "/") in CHECKED
                           or t.replace(".", "/") + ".py" in CHECKED_MODULES}
    assert in_checked_packages and in_checked_packages <= checked
