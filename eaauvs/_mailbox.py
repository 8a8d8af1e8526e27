"""Bounded mailboxes that cooperate with the simulated clock.

A mailbox is where the bus leaves messages for one subscriber. It is bounded:
``drop_oldest`` streams (sensor samples, telemetry) keep the newest messages
and count what they dropped; ``lossless`` streams (commands, events) never
drop silently, they count overflow and report it. ``get`` waits without
holding simulated time back, and a ``put`` marks the waiting task busy before
it runs (see :mod:`eaauvs._clock`).
"""

from __future__ import annotations

import asyncio
from collections import deque
from typing import Generic, TypeVar

from ._clock import Activity

__all__ = ["Mailbox"]

T = TypeVar("T")


class Mailbox(Generic[T]):
    __slots__ = ("_items", "_maxlen", "_lossless", "_activity", "_waiter", "dropped", "received")

    def __init__(self, activity: Activity, maxlen: int = 64, lossless: bool = False) -> None:
        if maxlen < 1:
            raise ValueError("a mailbox holds at least one message")
        self._items: deque[T] = deque()
        self._maxlen = maxlen
        self._lossless = lossless
        self._activity = activity
        self._waiter: asyncio.Future[None] | None = None
        self.dropped = 0
        self.received = 0

    def __len__(self) -> int:
        return len(self._items)

    def put(self, item: T) -> bool:
        """Leave ``item``; returns False when something had to be dropped."""
        self.received += 1
        ok = True
        items = self._items
        if len(items) >= self._maxlen:
            self.dropped += 1
            ok = False
            if self._lossless:
                # A lossless stream keeps the backlog and refuses the newcomer;
                # the caller reports the overflow as an event.
                return False
            items.popleft()
        items.append(item)
        w = self._waiter
        if w is not None:
            self._waiter = None
            if not w.done():
                self._activity.enter()
                w.set_result(None)
        return ok

    def get_nowait(self) -> T | None:
        return self._items.popleft() if self._items else None

    def drain(self) -> list[T]:
        """Everything waiting, oldest first, without blocking."""
        items = list(self._items)
        self._items.clear()
        return items

    async def get(self) -> T:
        """The oldest message, waiting for one if none is there."""
        items = self._items
        while not items:
            fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
            self._waiter = fut
            self._activity.leave()
            try:
                await fut
            except asyncio.CancelledError:
                if fut.cancelled():
                    self._activity.enter()
                if self._waiter is fut:
                    self._waiter = None
                raise
        return items.popleft()

    def __aiter__(self) -> "Mailbox[T]":
        return self

    async def __anext__(self) -> T:
        return await self.get()
