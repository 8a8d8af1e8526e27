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
