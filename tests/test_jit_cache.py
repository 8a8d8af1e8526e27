"""numba's on-disk cache notices an edit to a compiled callee in another file (eaauvs/_numba_cache.py).

The proof runs real processes on real files: a package (a compiled law, a module of constants, a kernel
that calls the one and reads the other) is written to a temporary directory, run in a fresh interpreter,
edited, and run again; numba alone, the same way, runs the old law. The other tests check that what the
project's kernels read is in their stamp, and that every module with a caching kernel installs the locator
before it decorates one.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

numba = pytest.importorskip("numba")

from eaauvs import _numba_cache, kinematics  # noqa: E402  (loads numba)

LAW = """\
from numba import njit

GAIN = 2.0


@njit(cache=True)
def law(x):
    return GAIN * x
"""

KERNEL = """\
from numba import njit

from .law import law
from .sizes import OFFSET


@njit(cache=True)
def kernel(x):
    return law(x) + OFFSET
"""

#: a constant the kernel reads, in a module without compiled code
SIZES = "OFFSET = 1.0\n"

#: runs ``tiny.caller.kernel(1.0)``, with the package watched (``watched DIR``) or with numba's locators alone
#: (``plain``), and prints what it returned, its cache hits and misses, and how many functions numba compiled
RUN = """
import json, sys
if sys.argv[1] == "watched":
    from eaauvs import _numba_cache
    _numba_cache.watch(sys.argv[2])
from numba.core import event

compiled = []

class Count(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__name__)

    def on_end(self, ev):
        pass

event.register("numba:compile", Count())
from tiny.caller import kernel

value = kernel(1.0)
print(json.dumps({"value": value, "hits": sum(kernel.stats.cache_hits.values()),
                  "misses": sum(kernel.stats.cache_misses.values()), "compiled": sorted(compiled)}))
"""


def tiny_package(tmp_path: Path) -> Path:
    """``tiny/`` (``law.py``, ``sizes.py``, ``caller.py``) under ``tmp_path/src``; returns its directory."""
    package = tmp_path / "src" / "tiny"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "law.py").write_text(LAW)
    (package / "sizes.py").write_text(SIZES)
    (package / "caller.py").write_text(KERNEL)
    return package


def run(package: Path, mode: str) -> dict:
    """What ``RUN`` printed, in a fresh interpreter, with the cache beside the package (``__pycache__``)."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_CACHE_LOCATOR_CLASSES")}
    env["PYTHONPATH"] = os.pathsep.join([str(package.parent), str(REPO)])
    args = [sys.executable, "-c", RUN, mode] + ([str(package)] if mode == "watched" else [])
    proc = subprocess.run(args, capture_output=True, text=True, timeout=100, env=env, cwd=package.parent,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def edit(path: Path, old: str, new: str) -> None:
    """Replace ``old`` by ``new`` (same size, as a one-digit edit is) and move the file's mtime on."""
    path.write_text(path.read_text().replace(old, new))
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 5_000_000_000))


@pytest.mark.slow
def test_an_edit_to_a_callee_recompiles_its_caller_and_no_edit_loads_it(tmp_path):
    package = tiny_package(tmp_path)
    cold = run(package, "watched")
    assert cold["value"] == 3.0 and cold["misses"] == 1 and cold["hits"] == 0
    assert cold["compiled"] == ["kernel", "law"]
    assert list((package / "__pycache__").glob("caller.kernel-*.nbi"))

    warm = run(package, "watched")  # nothing edited: loaded from the cache, nothing compiled
    assert warm == {"value": 3.0, "hits": 1, "misses": 0, "compiled": []}

    edit(package / "law.py", "GAIN = 2.0", "GAIN = 5.0")
    edited = run(package, "watched")
    assert edited["value"] == 6.0  # 5 * 1 + 1: the new law
    assert edited["misses"] == 1 and edited["hits"] == 0 and "kernel" in edited["compiled"]

    again = run(package, "watched")  # compiled once, then loaded
    assert again == {"value": 6.0, "hits": 1, "misses": 0, "compiled": []}

    edit(package / "sizes.py", "OFFSET = 1.0", "OFFSET = 4.0")  # no compiled code there, but imported
    moved = run(package, "watched")
    assert moved["value"] == 9.0 and moved["misses"] == 1 and "kernel" in moved["compiled"]


@pytest.mark.slow
def test_without_it_numba_runs_the_old_callee(tmp_path):
    """What the locator prevents: numba alone stamps a kernel with its own file only. If a numba release
    tracks its callees' files, this fails, and the locator may go."""
    package = tiny_package(tmp_path)
    assert run(package, "plain")["value"] == 3.0
    edit(package / "law.py", "GAIN = 2.0", "GAIN = 5.0")
    stale = run(package, "plain")
    assert stale["value"] == 3.0 and stale["hits"] == 1 and stale["compiled"] == []


def caching_kernel_files() -> list[Path]:
    """The project's files that compile a function with ``cache=True``."""
    return [Path(p) for p in _numba_cache.dependency_files() if any(
        isinstance(n, ast.keyword) and n.arg == "cache" and getattr(n.value, "value", None) is True
        for n in ast.walk(ast.parse(Path(p).read_text())))]


def test_every_module_with_a_caching_kernel_installs_the_locator_before_it_decorates():
    """numba stamps a cache when it decorates: above its first kernel, a module takes ``njit`` from
    eaauvs.kinematics (public, for the plug-ins) or eaauvs._numba_cache (in eaauvs), or imports one of them."""
    installers = ("eaauvs.kinematics", "eaauvs._numba_cache")
    missing = []
    for path in caching_kernel_files():
        tree = ast.parse(path.read_text())
        package = _module_name(path).rpartition(".")[0] if path.name != "__init__.py" else _module_name(path)
        kernels = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
                   and any("cache=True" in ast.unparse(d) for d in n.decorator_list)]
        installs = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and importlib.util.resolve_name(
            "." * n.level + (n.module or ""), package) in installers
            or isinstance(n, ast.Import) and any(a.name in installers for a in n.names)]
        if not installs or min(installs) > min(kernels, default=min(installs)):
            missing.append(str(path.relative_to(REPO)))
    assert not missing, f"take njit from eaauvs.kinematics in: {missing}"


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _origins(module: str, name: str, seen: set[tuple[str, str]]) -> list[Path]:
    """The project files a module-level ``name`` of ``module`` is bound through: the module's own, and, if
    it imports the name (``from X import name``), X's, up to the module that assigns it."""
    if (module, name) in seen or module.split(".")[0] not in ("eaauvs", "vehicles", "agents"):
        return []
    seen.add((module, name))
    spec = importlib.util.find_spec(module)
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return []
    path = Path(spec.origin)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = [path]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            source = importlib.util.resolve_name("." * node.level + (node.module or ""), package or module)
            for alias in node.names:
                if (alias.asname or alias.name) == name:
                    found += _origins(source, alias.name, seen)
    return found


def _names_read(code) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if inspect.iscode(const):
            names |= _names_read(const)
    return names


def test_what_a_project_kernel_reads_is_in_its_stamp():
    """A compiled callee's file, a global constant's (through every ``from X import``), a factory's
    (``rk4_for``'s Runge-Kutta stages): each is among the files whose digest every project kernel's stamp
    holds, so an edit to it compiles the kernels again."""
    from numba.core.dispatcher import Dispatcher

    watched = {Path(p) for p in _numba_cache.dependency_files()}
    unwatched: set[str] = set()
    for path in caching_kernel_files():
        module = importlib.import_module(_module_name(path))
        todo = [v.py_func for v in vars(module).values() if isinstance(v, Dispatcher)]
        done: set[object] = set()
        while todo:
            func = todo.pop()
            if func in done:
                continue
            done.add(func)
            cells = [c.cell_contents for c in func.__closure__ or ()]
            reads = [(n, func.__globals__[n]) for n in _names_read(func.__code__) if n in func.__globals__]
            for name, value in reads + [("", c) for c in cells]:
                if isinstance(value, Dispatcher):
                    todo.append(value.py_func)
                    files = [Path(inspect.getfile(value.py_func))]
                elif inspect.ismodule(value):  # ``forces.damping_add``: the module's file, and its kernels
                    todo += [getattr(value, n).py_func for n in _names_read(func.__code__)
                             if isinstance(getattr(value, n, None), Dispatcher)]
                    files = [Path(value.__file__)] if getattr(value, "__file__", None) else []
                elif callable(value) or not name:
                    continue
                else:
                    files = _origins(func.__module__, name, set())
                unwatched |= {f"{f.relative_to(REPO)} ({name or 'closure'}, read by {func.__qualname__})"
                              for f in files if _numba_cache._watched(str(f)) and f not in watched}
    assert not unwatched, sorted(unwatched)


def test_functions_outside_the_project_keep_numbas_locators(tmp_path, monkeypatch):
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    outside = numba.njit(cache=True)(_double)
    assert type(outside._cache._impl.locator).__name__ == "UserProvidedCacheLocator"
    inside = kinematics.skew._cache._impl.locator
    assert isinstance(inside, _numba_cache.ProjectLocator)
    assert type(inside._inner).__name__ in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
    assert inside.get_cache_path() == inside._inner.get_cache_path()  # where numba's own would cache it
    stamp = inside.get_source_stamp()
    assert len(stamp) == 2 and stamp[1] == _numba_cache._dependency_digest()
    names = {str(Path(p).relative_to(REPO)) for p in _numba_cache.dependency_files()}
    assert {"eaauvs/kinematics.py", "vehicles/forces/damping.py", "agents/perception/filter_kernels/update.py",
            "agents/perception/filter_kernels/layout.py", "eaauvs/_rigid_body.py"} <= names
    assert "eaauvs/_bus.py" not in names  # an edit to the framework compiles nothing


def _double(x):
    return 2 * x


def test_a_watched_package_is_scanned_and_an_edit_moves_the_digest_in_process(tmp_path):
    package = tiny_package(tmp_path)
    before = _numba_cache._dependency_digest()
    _numba_cache.watch(package)
    try:
        assert {str(package / name) for name in ("law.py", "sizes.py", "caller.py")} <= set(
            _numba_cache.dependency_files())
        first = _numba_cache._dependency_digest()
        assert first != before and _numba_cache._dependency_digest() == first
        edit(package / "sizes.py", "OFFSET = 1.0", "OFFSET = 7.0")
        assert _numba_cache._dependency_digest() != first
    finally:
        _numba_cache._roots.remove(str(package.resolve()))
        _numba_cache._files = None
    assert _numba_cache._dependency_digest() == before
