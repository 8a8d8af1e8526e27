"""numba's compilation cache, as ``eaauvs run`` sees it: a cold cache says so once, before it compiles.

The simulator's kernels (the plants' dynamics, the estimation filters) are
numba functions with ``cache=True``: the first run compiles them (10 to 40 s
on the reference machine, depending on the vehicle and the agents) and numba
keeps the machine code beside each module, in its ``__pycache__`` (a fresh
clone, a package installed where it may write), else in the user's cache
(``~/.cache/numba``), or in ``NUMBA_CACHE_DIR`` when that is set; later runs
load it (tenths of a second). The cache holds per source file, Python and
numba version, and CPU, so a fresh clone, an edited kernel or an upgrade
compiles again, once.

numba alone would stamp a kernel's cache with its own file only, and a fused
kernel calls laws of other files (``rk4_for``, ``coriolis_times``,
``damping_add``, the filters' ``_joseph``) and reads their constants: after an
edit to one of those it would load its old machine code, the old law, with no
sign. :mod:`eaauvs._numba_cache` prevents it: importing it installs a cache
locator whose stamp for a project function (under ``eaauvs/``, ``vehicles/``,
``agents/``) adds one digest of the project's files with compiled code and of
the project modules they import, found once per process (about 10 ms). An
edit to any of them compiles every project kernel again, once (10 to 40 s);
an edit elsewhere compiles nothing; where numba keeps the cache, and what it
does for other code, are unchanged. numba stamps a function when it is
decorated, so a kernel module takes ``njit`` (numba's own) from
:mod:`eaauvs.kinematics` (``from eaauvs.kinematics import njit``; in eaauvs,
from ``._numba_cache``), above its first ``@njit(cache=True)``;
tests/test_jit_cache.py checks that every one does, and proves the
recompilation with real processes.

:func:`announce_compilation` tells a user why a first run is slow, without
guessing where numba looks: it listens for numba's own ``numba:compile``
event, which numba broadcasts only when a function is compiled, not when it
is loaded from the cache, and prints its sentence on the first such event of
a function that caches. A warm run prints nothing and costs nothing: the
listener is not called.
"""

from __future__ import annotations

import sys
from typing import Any, Callable

__all__ = ["COMPILING", "announce_compilation"]

COMPILING = ("eaauvs: compiling the simulator's kernels once (10 to 40 s, for this vehicle and these agents); "
             "later runs start at once")


def _caches(dispatcher: Any) -> bool:
    """Whether a numba dispatcher keeps what it compiles (``cache=True``)."""
    cache = getattr(dispatcher, "_cache", None)
    return cache is None or type(cache).__name__ != "NullCache"


def announce_compilation(write: Callable[[str], None] | None = None) -> Callable[[], None]:
    """Have ``write`` (default: a line on standard error) say :data:`COMPILING` once, when numba first compiles
    a caching kernel in this process; return the function that stops listening.

    Does nothing if numba is not imported yet: the plug-ins of a mission import their kernels when the mission
    is loaded (before this is called), and a mission without them has nothing to compile.
    """
    if "numba" not in sys.modules:
        return lambda: None
    from numba.core import event

    def default(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    say = write or default

    class FirstCompile(event.Listener):
        said = False

        def on_start(self, ev: Any) -> None:
            if not self.said and _caches((ev.data or {}).get("dispatcher")):
                self.said = True
                say(COMPILING)

        def on_end(self, ev: Any) -> None:
            pass

    listener = FirstCompile()
    event.register("numba:compile", listener)
    return lambda: event.unregister("numba:compile", listener)
