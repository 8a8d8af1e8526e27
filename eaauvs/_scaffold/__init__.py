"""``eaauvs new``: the skeleton of an installable plug-in package.

``eaauvs new agent NAME``, ``eaauvs new behaviour NAME`` and ``eaauvs new
vehicle NAME`` write, into ``./NAME`` or ``--dir DIR``::

    pyproject.toml               the distribution eaauvs-NAME, its entry point NAME
    README.md                    what it is, how to install, run and test it
    src/MODULE/__init__.py       re-exports the class
    src/MODULE/<kind>.py         the class and its pydantic parameter model
    missions/NAME.yaml           a mission that uses it, with success criteria
    tests/test_MODULE.py         pytest: runs the mission headless and checks its summary

MODULE is NAME with '-' turned into '_'; the class is NAME in CamelCase. The
package imports only the public names of ``eaauvs``. It installs with
``pip install -e .`` and passes its own tests as it is.

The templates are package data (``templates/<kind>/``, with ``common/`` for
what every kind shares): ``string.Template`` text, ``.tmpl`` appended to each
file's name; ``__module__`` and ``__name__`` in a path stand for MODULE and
NAME.
"""

from __future__ import annotations

import importlib.metadata as md
import importlib.util
import keyword
import re
from dataclasses import dataclass
from pathlib import Path
from string import Template

from .._errors import EaauvsError

__all__ = ["KINDS", "Scaffold", "create", "plan"]

KINDS = {"agent": "eaauvs.agents", "behaviour": "eaauvs.behaviours", "vehicle": "eaauvs.vehicles"}
TEMPLATES = Path(__file__).resolve().parent / "templates"
SUFFIX = ".tmpl"
_NAME = re.compile(r"^[a-z][a-z0-9]*(?:[-_][a-z0-9]+)*$")


@dataclass(frozen=True)
class Scaffold:
    """What ``eaauvs new`` will write: the names it derives from NAME, and where."""

    kind: str
    name: str  # the entry point's name, the mission's ``type``
    module: str  # the import package
    cls: str  # the class
    dist: str  # the distribution
    directory: Path

    @property
    def group(self) -> str:
        return KINDS[self.kind]

    def variables(self) -> dict[str, str]:
        from .. import __version__

        major, minor = __version__.split(".")[:2]
        return {"name": self.name, "module": self.module, "cls": self.cls, "dist": self.dist, "kind": self.kind,
                "group": self.group, "eaauvs_requirement": f"eaauvs>={major}.{minor}"}


def _camel(name: str) -> str:
    return "".join(part[:1].upper() + part[1:] for part in re.split(r"[-_]", name))


def plan(kind: str, name: str, directory: Path | None = None) -> Scaffold:
    """The scaffold for ``kind`` NAME, or :class:`EaauvsError` with a sentence saying why there can be none."""
    if kind not in KINDS:
        raise EaauvsError(f"there is no plug-in kind {kind!r}; expected one of: {', '.join(KINDS)}")
    if not _NAME.match(name):
        raise EaauvsError(f"{name!r} cannot name a plug-in: use lower-case letters and digits, with single '-' or "
                          "'_' between words, starting with a letter (e.g. 'fouling-detector')")
    module = name.replace("-", "_")
    if keyword.iskeyword(module) or keyword.issoftkeyword(module):
        raise EaauvsError(f"{name!r} cannot name a plug-in: its package would be {module!r}, a Python keyword")
    try:
        found = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        found = None
    if found is not None and found.origin in (None, "namespace"):
        cwd = Path.cwd().resolve()
        if all(Path(p).resolve().parent == cwd for p in found.submodule_search_locations or []):
            found = None  # a bare directory in the current one, importable only as a namespace: no module
    if found is not None:
        where = found.origin or (list(found.submodule_search_locations or []) or ["?"])[0]
        raise EaauvsError(f"{name!r} cannot name a plug-in: its package {module!r} would clash with the module of "
                          f"that name already importable here ({where}); choose another name")
    for ep in md.entry_points(group=KINDS[kind]):
        if ep.name == name:
            dist = getattr(ep, "dist", None)
            origin = f"distribution '{dist.name} {dist.version}'" if dist is not None else "an unknown distribution"
            raise EaauvsError(f"a plug-in named {name!r} is already registered in {KINDS[kind]} (entry point "
                              f"'{ep.name} = {ep.value}' of {origin}); choose another name")
    target = Path(name) if directory is None else directory
    if target.exists() and not target.is_dir():
        raise EaauvsError(f"{target} exists and is not a directory; give another --dir")
    if target.is_dir() and any(target.iterdir()):
        raise EaauvsError(f"{target} already exists and is not empty; give another --dir, or remove it")
    return Scaffold(kind, name, module, _camel(name), f"eaauvs-{name}", target)


def _templates(kind: str) -> list[tuple[Path, Path]]:
    """(template file, its path relative to the package root), the kind's own over the common ones."""
    out: dict[Path, Path] = {}
    for root in (TEMPLATES / "common", TEMPLATES / kind):
        for path in sorted(root.rglob(f"*{SUFFIX}")):
            rel = path.relative_to(root)
            out[rel.with_name(rel.name[: -len(SUFFIX)])] = path
    return [(src, rel) for rel, src in sorted(out.items())]


def create(kind: str, name: str, directory: Path | None = None) -> tuple[Scaffold, list[Path]]:
    """Write the plug-in package; return its scaffold and the files written, relative to its directory."""
    scaffold = plan(kind, name, directory)
    values = scaffold.variables()
    written: list[Path] = []
    try:
        for src, rel in _templates(kind):
            rel = Path(*(part.replace("__module__", scaffold.module).replace("__name__", scaffold.name)
                         for part in rel.parts))
            text = Template(src.read_text(encoding="utf-8")).substitute(values)
            dest = scaffold.directory / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_text(text, encoding="utf-8")
            written.append(rel)
    except OSError as exc:
        raise EaauvsError(f"cannot write the plug-in package in {scaffold.directory}: "
                          f"{exc.strerror or exc}{f': {exc.filename}' if exc.filename else ''}") from exc
    return scaffold, written
