"""Start-up: a command imports what it uses, and a cold numba cache says so once.

What is asserted is what a process loaded (``sys.modules`` after the command, in a fresh interpreter) and what
it printed; no timing is asserted here. What a command costs (wall and CPU time against ``python -c "import
zenoh"``) is ``bench/bench_startup.py``'s (BENCHMARKS.md, "Start-up").
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys

import pytest
from conftest import REPO, run_cli

#: runs ``eaauvs._cli.main(ARGS)`` and prints, as its last line on standard error, the exit code and the modules
#: the process then holds
WRAPPER = """
import json, sys
from eaauvs._cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
sys.stdout.flush()
print(json.dumps({"code": code, "modules": sorted(sys.modules)}), file=sys.stderr)
"""

#: what a mission's plug-ins may need, and what a command that runs nothing must not load
HEAVY = ("numba", "llvmlite", "cv2", "matplotlib", "scipy", "vehicles", "agents")


def loaded(*args: str, env: dict[str, str] | None = None) -> tuple[int, set[str], str]:
    """(exit code, the modules loaded, the output) of ``eaauvs ARGS`` in a fresh interpreter."""
    proc = subprocess.run([sys.executable, "-c", WRAPPER, *args], capture_output=True, text=True, timeout=120,
                          cwd=REPO, env={**os.environ, **(env or {})}, stdin=subprocess.DEVNULL)
    *rest, last = proc.stderr.rstrip("\n").split("\n")
    report = json.loads(last)
    return report["code"], set(report["modules"]), proc.stdout + "\n".join(rest)


def tops(modules: set[str]) -> set[str]:
    return {m.split(".")[0] for m in modules}


def test_help_loads_nothing_heavy():
    code, modules, out = loaded("--help")
    assert code == 0 and "run a mission" in out
    framework = {*HEAVY, "pydantic", "numpy", "zenoh", "yaml", "mcap", "rich", "cryptography"}
    assert not tops(modules) & framework, sorted(tops(modules) & framework)
    assert {m for m in modules if m.startswith("eaauvs.")} <= {"eaauvs._cli", "eaauvs._errors"}


def test_importing_eaauvs_loads_no_submodule_until_a_name_is_used():
    code = ("import sys, eaauvs; before = sorted(m for m in sys.modules if m.startswith('eaauvs.')); "
            "from eaauvs import Agent; after = sorted(sys.modules); "
            "print(before, 'eaauvs._agent' in after, 'eaauvs._runtime' in after, "
            "sorted({m.split('.')[0] for m in after} & {'zenoh', 'numba', 'scipy', 'cv2', 'vehicles'}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.stdout.split() == ["[]", "True", "False", "[]"], proc.stdout + proc.stderr


def test_validate_loads_the_plug_ins_the_mission_uses_and_no_other():
    code, modules, out = loaded("validate", "missions/default.yaml")
    assert code == 0 and "valid mission 'default'" in out
    used = {"vehicles.openrov", "agents.perception.depth", "agents.perception.heading", "agents.action.depth_hold",
            "agents.action.heading_hold"}
    assert used <= modules
    others = {"vehicles.torpedo", "vehicles.remus100", "vehicles.searazor", "agents.perception.ahrs",
              "agents.perception.filter_kernels", "agents.perception.camera_edges", "agents.perception.edge_pipeline",
              "agents.decision",
              "agents.safety", "agents.diagnostic", "agents.interface", "agents.behaviours.marine"}
    assert not modules & others, sorted(modules & others)
    # not OpenCV, matplotlib, scipy's solvers (numba imports the bare ``scipy`` to check its version), the
    # runtime, the recorder or the certificates; numba itself, as the OpenROV's module defines its kernels
    assert not tops(modules) & {"cv2", "matplotlib", "mcap", "cryptography", "rich"}
    assert not {"scipy.optimize", "scipy.linalg", "eaauvs._runtime", "eaauvs._recording"} & modules


def test_validate_of_a_mission_without_kernels_loads_no_numba_scipy_or_plant(tmp_path):
    mission = tmp_path / "idle.yaml"
    mission.write_text("name: idle\nvehicle: {type: idle}\nclock: {until: 1}\nagents: [{type: counter}]\n")
    code, modules, out = loaded("validate", str(mission))
    assert code == 0 and "valid mission 'idle'" in out
    assert not tops(modules) & {"numba", "llvmlite", "cv2", "matplotlib", "scipy"}, sorted(tops(modules))
    assert {m for m in modules if m.split(".")[0] in ("vehicles", "agents")} == {
        "vehicles", "vehicles.idle", "agents", "agents.counter"}


def test_agents_loads_and_checks_every_built_in_plug_in():
    """The built-ins load when first used; this is where a broken one shows, before any user meets it."""
    from eaauvs import Registry
    from eaauvs._registry import GROUPS

    lazy = Registry.from_entry_points()
    full = Registry.from_entry_points(load_all=True)
    for group in GROUPS:
        assert lazy.names(group) == full.names(group) and full.names(group)
        assert [p.name for p in full.all(group)] == full.names(group)
        assert all(p.origin.endswith("of distribution 'eaauvs 0.1.0'") for p in full.all(group))
    proc = run_cli("agents")
    assert proc.returncode == 0 and "safety-envelope" in proc.stdout, proc.stderr


def test_a_built_in_plug_in_is_imported_when_first_asked_for():
    code = ("import sys; from eaauvs import Registry; r = Registry.from_entry_points(); "
            "a = 'agents.perception.ahrs' in sys.modules; names = 'ahrs' in r.names('agents'); "
            "p = r.get('agents', 'ahrs'); "
            "print(a, names, 'agents.perception.ahrs' in sys.modules, p.obj.__name__, r.get('agents', 'nosuch'))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.stdout.split() == ["False", "True", "True", "Ahrs", "None"], proc.stdout + proc.stderr


def test_the_lazy_names_of_eaauvs_are_its_public_api_and_what_type_checkers_see():
    import eaauvs

    tree = ast.parse((REPO / "eaauvs" / "__init__.py").read_text())
    checked = next(n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING")
    seen = {(f".{'.' * (n.level - 1)}{n.module}", a.name) for n in checked.body if isinstance(n, ast.ImportFrom)
            for a in n.names}
    lazy = {(module, name) for module, names in eaauvs._MODULES.items() for name in names}
    assert seen == lazy
    assert set(eaauvs.__all__) <= {name for _, name in lazy} and set(eaauvs.__all__) <= set(dir(eaauvs))
    with pytest.raises(AttributeError, match="has no attribute 'Nosuch'"):
        eaauvs.Nosuch  # noqa: B018


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_cold_numba_cache_says_so_once_and_a_warm_one_says_nothing(tmp_path):
    from eaauvs._jit import COMPILING

    cache = tmp_path / "numba-cache"
    env = {"NUMBA_CACHE_DIR": str(cache)}
    cold = run_cli("run", "missions/default.yaml", "--until", "0.2", "--no-progress", env=env, timeout=540)
    assert cold.returncode in (0, 1), cold.stderr  # 0.2 s: the criteria are not evaluated yet
    lines = cold.stderr.splitlines()
    assert lines.count(COMPILING) == 1 and lines.index(COMPILING) < next(
        i for i, line in enumerate(lines) if line.startswith("eaauvs: mission 'default' started")), cold.stderr
    assert list(cache.rglob("*.nbi")), "numba wrote no cache index"
    warm = run_cli("run", "missions/default.yaml", "--until", "0.2", "--no-progress", env=env, timeout=120)
    assert warm.returncode == cold.returncode and COMPILING not in warm.stderr, warm.stderr
    assert "started" in warm.stderr


def test_validate_compiles_nothing_and_says_nothing_of_it(tmp_path):
    proc = run_cli("validate", "missions/default.yaml", env={"NUMBA_CACHE_DIR": str(tmp_path / "empty")})
    assert proc.returncode == 0 and "compiling" not in proc.stderr, proc.stderr
    assert not list((tmp_path / "empty").rglob("*.nbi"))


def test_the_announcement_ignores_kernels_that_do_not_cache(tmp_path, monkeypatch):
    """numba broadcasts ``numba:compile`` for every compilation; only a caching kernel's is a cold cache."""
    numba = pytest.importorskip("numba")
    from eaauvs._jit import COMPILING, announce_compilation

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))  # read when a kernel is decorated: cold here
    said: list[str] = []
    stop = announce_compilation(said.append)
    try:
        numba.njit(_once)(1.0)  # no cache: compiled in every process, nothing to announce
        assert said == []
        numba.njit(cache=True)(_twice)(2.0)
        numba.njit(cache=True)(_thrice)(2.0)
        assert said == [COMPILING]  # once per process
    finally:
        stop()
    assert list(tmp_path.rglob("*.nbi"))


def _once(x):
    return x + 1


def _twice(x):
    return 2 * x


def _thrice(x):
    return 3 * x
