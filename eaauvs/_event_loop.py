"""The event loop a mission runs on: uvloop's where it is installed, else asyncio's.

uvloop (libuv underneath, the asyncio API on top) runs the same coroutines
with the same ordering of ready callbacks (first in, first out), and its loop
iteration costs less: on the simulated clock, where every advance of time is
a few passes of the loop, missions run about 7 % faster with it
(BENCHMARKS.md). Nothing in EAAUVS depends on it: without it (Windows, or
``EAAUVS_LOOP=asyncio``) the standard loop runs everything the same way.
"""

from __future__ import annotations

import asyncio
import os
from typing import Any, Callable, Coroutine, TypeVar

__all__ = ["loop_factory", "run"]

T = TypeVar("T")


def loop_factory() -> Callable[[], asyncio.AbstractEventLoop] | None:
    """uvloop's loop constructor, or None for asyncio's (``EAAUVS_LOOP=asyncio`` asks for asyncio's)."""
    if os.environ.get("EAAUVS_LOOP", "").strip().lower() == "asyncio":
        return None
    try:
        import uvloop
    except ImportError:
        return None
    return uvloop.new_event_loop


def run(main: Coroutine[Any, Any, T]) -> T:
    """``asyncio.run(main)`` on the loop of :func:`loop_factory`."""
    with asyncio.Runner(loop_factory=loop_factory()) as runner:
        return runner.run(main)
