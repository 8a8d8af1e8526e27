"""numba's on-disk cache, made to notice an edit to any file a project kernel depends on; ``njit`` for the kernels.

numba stamps a ``cache=True`` function's cache with its own source file alone, so a kernel that calls a
compiled law of another module (a vehicle's fused step calling ``damping_add``, a filter calling ``_joseph``)
or reads its constants (a layout's offsets) would load its old machine code after that module is edited: the
old law, silently, until ``__pycache__`` is deleted.

Importing this module (it loads numba) puts :class:`ProjectLocator` first among numba's cache locators. For a
function defined under a watched package (``eaauvs``, ``vehicles``, ``agents``, beside this package; a test
or a plug-in adds its own with :func:`watch`), the source stamp numba keeps in the cache's index is the
file's own and one digest of :func:`dependency_files`: the watched files with compiled code (their text says
``njit`` or imports numba) and the watched modules their top-level imports name, transitively (the layouts'
offsets, ``eaauvs._rigid_body``'s Runge-Kutta stages, ``STATE_SIZE``). The files are found once per process
(about 10 ms: every watched file is read), their contents hashed again only when one's mtime or size moves.
An edit to one of them compiles every project kernel again, once; an edit elsewhere (the runtime, the bus,
the CLI) compiles nothing, and an unchanged tree loads every kernel from the cache. Where the cache lives
(``NUMBA_CACHE_DIR``, the ``__pycache__`` beside the module, the user's cache) is what numba's own
locators say; functions outside the watched packages keep numba's behaviour; ``NUMBA_CACHE_LOCATOR_CLASSES``,
when set, replaces numba's locator list and so this one too.

numba stamps a cache when it decorates the function, so a kernel module takes :data:`njit` (numba's own)
from here or from :mod:`eaauvs.kinematics` (the public module, which imports this one; the built-in plug-ins
use it), above its first ``@njit(cache=True)``; tests/test_jit_cache.py checks that every one does, and that
what the project's kernels read is in the stamp.
"""

from __future__ import annotations

import hashlib
import os
import re
from typing import Any

from numba import njit
from numba.core import caching

__all__ = ["ProjectLocator", "dependency_files", "install", "njit", "watch"]

#: what marks a file as one with compiled code (its own kernels, a factory of them, a numba extension)
MARKERS = (b"njit", b"from numba", b"import numba")
#: a top-level import: ``from SOURCE import NAMES`` (parenthesised over lines, or to the line's end), ``import PLAIN``
_IMPORT = re.compile(rb"\n(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)|import[ \t]+([^\n#]+))")

_top = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
#: the watched package directories (real paths)
_roots: list[str] = [os.path.join(_top, name) for name in ("eaauvs", "vehicles", "agents")]
_files: list[tuple[str, str]] | None = None  # (path, dotted module name), found once
_digests: dict[tuple[Any, ...], bytes] = {}  # the digest, by the files' (mtime, size)


def watch(*directories: str | os.PathLike[str]) -> None:
    """Watch the packages in ``directories`` too (a plug-in's own kernels; the tests' packages)."""
    global _files
    for directory in directories:
        path = os.path.realpath(directory)
        if path not in _roots:
            _roots.append(path)
    _files = None


def _watched(py_file: str) -> bool:
    path = os.path.realpath(py_file)
    return any(path.startswith(root + os.sep) for root in _roots)


def dependency_files() -> list[str]:
    """The watched files every project kernel's stamp holds: those with compiled code, and what they import.

    A file has compiled code when it says ``njit`` or imports numba; what it imports are the watched modules
    its top-level imports name (``from .law import GAIN``: ``law.py``; ``from eaauvs import X``: eaauvs's
    ``__init__.py``), and theirs in turn, whether it reads a law, a constant or a type. Imports in a function
    or under ``if TYPE_CHECKING:`` (indented) are not followed: nothing they bind is compiled in.
    """
    global _files
    if _files is None:
        texts: dict[str, bytes] = {}
        modules: dict[str, str] = {}  # dotted name: path
        for root in _roots:
            top = os.path.dirname(root)
            for folder, dirs, names in os.walk(root):
                dirs[:] = sorted(d for d in dirs if d != "__pycache__")
                for name in sorted(names):
                    if name.endswith(".py"):
                        path = os.path.join(folder, name)
                        with open(path, "rb") as f:
                            texts[path] = f.read()
                        parts = os.path.relpath(path, top)[:-3].split(os.sep)
                        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
        todo = [path for path, text in texts.items() if any(marker in text for marker in MARKERS)]
        found = set(todo)
        module_of = {path: module for module, path in modules.items()}
        while todo:
            path = todo.pop()
            for module in _imported(module_of[path], path.endswith("__init__.py"), texts[path]):
                dep = modules.get(module)
                if dep is not None and dep not in found:
                    found.add(dep)
                    todo.append(dep)
        _files = [(path, module_of[path]) for path in sorted(found)]
    return [path for path, _ in _files]


def _imported(module: str, is_package: bool, text: bytes) -> list[str]:
    """The modules the top-level imports of ``module`` name: a module, and each imported name as a submodule."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    out = []
    for match in _IMPORT.finditer(b"\n" + text):
        source, names, plain = (g.decode() if g else "" for g in match.groups())
        if plain:
            out += [item.split()[0] for item in plain.split(",") if item.strip()]
            continue
        dots = len(source) - len(source.lstrip("."))
        base = ".".join(package[:len(package) - dots + 1] + [source[dots:]]).strip(".") if dots else source
        items = re.sub(r"#[^\n]*", "", names).replace("(", "").replace(")", "").split(",")
        out += [base] + [f"{base}.{item.split()[0]}" for item in items if item.strip()]
    return out


def _dependency_digest() -> bytes:
    """One digest of the dependency files' names and contents (rehashed when one's mtime or size moves)."""
    dependency_files()
    assert _files is not None
    stats: list[tuple[int, int] | None] = []
    for path, _ in _files:
        try:
            st = os.stat(path)
            stats.append((st.st_mtime_ns, st.st_size))
        except FileNotFoundError:
            stats.append(None)
    key = tuple(stats)
    digest = _digests.get(key)
    if digest is None:
        h = hashlib.sha256()
        for (path, name), stat in zip(_files, stats):
            h.update(name.encode() + b"\0")
            if stat is not None:
                with open(path, "rb") as f:
                    h.update(hashlib.sha256(f.read()).digest())
        digest = _digests[key] = h.digest()
    return digest


class ProjectLocator(caching._CacheLocator):
    """numba's own locator for a watched function, with the watched kernel files' digest in its stamp."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self._py_file = inner._py_file  # numba's warnings about uncachable functions name it

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> ProjectLocator | None:
        if not _watched(py_file):
            return None
        for other in _impl_class()._locator_classes:
            if other is not cls:
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
        return None

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        return self._inner.get_cache_path()

    def get_source_stamp(self) -> Any:
        return self._inner.get_source_stamp(), _dependency_digest()

    def get_disambiguator(self) -> str:
        # its own index files: a process where a kernel was decorated before this was installed keeps numba's,
        # and the two do not overwrite each other's
        return f"{self._inner.get_disambiguator()}d"


def _impl_class() -> Any:
    return getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")  # the older name


def install() -> None:
    """Put :class:`ProjectLocator` first among numba's cache locators (idempotent; done on import)."""
    locators = _impl_class()._locator_classes
    if ProjectLocator not in locators:
        locators.insert(0, ProjectLocator)


install()
