"""Clocks: a deterministic simulated clock and the wall clock.

All agent timing comes from the clock injected into the runtime; nothing in the
framework reads ``time.time()`` behind its back. Times are integer nanoseconds
since mission start internally (``now_ns``) so that periodic schedules
``t0 + k*dt`` are exact and reproducible; ``now()`` gives float seconds.

The simulated clock advances only when every participant is waiting on it or
on an empty mailbox and nothing is in flight. Participants are the agent tasks
(and the runtime's own periodic tasks). Each framework wait point (a clock
sleep, a mailbox get) marks its task idle; whoever wakes it (the clock driver,
or a mailbox put) marks it busy again *before* it runs, so the driver never
races ahead of a woken task. A task that awaits anything else (I/O, a thread)
simply stays busy, and simulated time waits for it.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import logging
import time
from abc import ABC, abstractmethod
from typing import Callable


__all__ = ["Clock", "SimClock", "WallClock", "Activity", "Ticker", "NS_PER_S", "to_ns"]

log = logging.getLogger("eaauvs.clock")

NS_PER_S = 1_000_000_000
YIELD_EVERY = 256  # advances of tickers alone after which the driver passes through the event loop once


def to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds, rounded to the nearest nanosecond."""
    return int(round(seconds * NS_PER_S))


class Activity:
    """Counts busy participants; the simulated clock may advance at zero.

    The wall clock uses a no-op subclass, so mailboxes and sleeps can call it
    unconditionally.
    """

    __slots__ = ("busy", "_idle")

    def __init__(self) -> None:
        self.busy = 0
        self._idle: asyncio.Event | None = None

    def enter(self) -> None:
        self.busy += 1

    def leave(self) -> None:
        self.busy -= 1
        if self.busy <= 0 and self._idle is not None:
            self._idle.set()

    async def wait_idle(self) -> None:
        if self._idle is None:
            self._idle = asyncio.Event()
        while self.busy > 0:
            self._idle.clear()
            await self._idle.wait()


class _NoActivity(Activity):
    __slots__ = ()

    def enter(self) -> None:  # noqa: D102 - nothing to count on the wall clock
        pass

    def leave(self) -> None:  # noqa: D102
        pass


class Clock(ABC):
    """What agents see of time: ``now``, ``now_ns`` and sleeping until a time."""

    simulated: bool
    activity: Activity

    @abstractmethod
    def now_ns(self) -> int:
        """Nanoseconds since mission start."""

    def now(self) -> float:
        """Seconds since mission start."""
        return self.now_ns() / NS_PER_S

    @abstractmethod
    async def sleep_until_ns(self, t_ns: int) -> None:
        """Return once the clock reads at least ``t_ns``."""

    async def sleep(self, seconds: float) -> None:
        await self.sleep_until_ns(self.now_ns() + to_ns(max(0.0, seconds)))

    async def sleep_until(self, t: float) -> None:
        await self.sleep_until_ns(to_ns(t))

    def wall_time(self) -> float:
        """Monotonic wall seconds, for measuring cost (never for agent timing)."""
        return time.perf_counter()


class WallClock(Clock):
    """Real time, from the monotonic clock, starting at zero when created."""

    simulated = False

    def __init__(self) -> None:
        self.activity = _NoActivity()
        self._t0 = time.monotonic_ns()

    def now_ns(self) -> int:
        return time.monotonic_ns() - self._t0

    async def sleep_until_ns(self, t_ns: int) -> None:
        delay = (t_ns - self.now_ns()) / NS_PER_S
        await asyncio.sleep(delay if delay > 0 else 0)


class Ticker:
    """A periodic callback of the simulated clock: ``fire(t_ns)`` at each multiple of its period, from its
    first time, with no task to wake (:meth:`SimClock.every`). ``cancel`` stops it."""

    __slots__ = ("fire", "period_ns", "_cancelled")

    def __init__(self, fire: Callable[[int], None], period_ns: int) -> None:
        if period_ns <= 0:
            raise ValueError("a ticker's period is at least one nanosecond")
        self.fire = fire
        self.period_ns = period_ns
        self._cancelled = False

    def cancelled(self) -> bool:
        return self._cancelled

    def cancel(self) -> None:
        self._cancelled = True


class SimClock(Clock):
    """Discrete-event simulated time, as fast as the participants allow.

    Run :meth:`drive` as a task; it advances to the earliest pending wake-up
    whenever :attr:`activity` reports no busy participant. Wake-ups at the same
    instant are released in the order they were requested, which is what makes
    a seeded mission reproducible byte for byte.

    A wake-up is a sleeping task's, or a :class:`Ticker`'s (:meth:`every`: the
    runtime's periodic agents with a synchronous step). When every wake-up of an
    instant is a ticker's, the driver calls them itself, in order, without a
    pass through the event loop; otherwise each ticker is called from the loop
    in its turn among the woken tasks. Either way the order is the one the
    wake-ups were requested in, and what a callback wakes (a mailbox's task)
    runs after all of them, as it would after tasks woken at that instant.
    """

    simulated = True

    def __init__(self) -> None:
        self.activity = Activity()
        self._now = 0
        self._heap: list[tuple[int, int, asyncio.Future[None] | Ticker]] = []
        self._seq = itertools.count()
        self._stopped = False
        self.advances = 0
        # Whether something from outside the loop (a remote sample) is on its way in; None: not known, so
        # the driver always gives such callbacks one pass of the loop before time moves on.
        self.external_pending: Callable[[], bool] | None = None

    def now_ns(self) -> int:
        return self._now

    def now(self) -> float:
        return self._now / NS_PER_S

    async def sleep_until_ns(self, t_ns: int) -> None:
        if t_ns <= self._now:
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._heap, (t_ns, next(self._seq), fut))
        activity = self.activity
        activity.leave()
        try:
            await fut
        except asyncio.CancelledError:
            if fut.cancelled():  # the driver did not wake us, so it did not count us busy
                activity.enter()
            raise

    def every(self, first_ns: int, period_ns: int, fire: Callable[[int], None]) -> Ticker:
        """Call ``fire(t_ns)`` at ``first_ns`` and every ``period_ns`` after, as a sleeper woken then would
        run (a ticker is not a participant: the clock does not wait for it, it runs within the advance)."""
        ticker = Ticker(fire, period_ns)
        heapq.heappush(self._heap, (max(first_ns, self._now), next(self._seq), ticker))
        return ticker

    @staticmethod
    def _fire(ticker: Ticker, t: int) -> None:
        """``ticker.fire(t)``; one that raises is cancelled and logged (the runtime's own catch their
        agent's exceptions and hand them to its supervisor)."""
        try:
            ticker.fire(t)
        except Exception:
            ticker.cancel()
            log.exception("a ticker of the simulated clock raised at t = %d ns; it is cancelled", t)

    def _fire_soon(self, ticker: Ticker, t: int) -> None:
        """A ticker called from the loop, in its turn among the tasks woken at ``t``."""
        try:
            if not ticker._cancelled:
                self._fire(ticker, t)
                if not ticker._cancelled:
                    heapq.heappush(self._heap, (t + ticker.period_ns, next(self._seq), ticker))
        finally:
            self.activity.leave()

    async def drive(self) -> None:
        """Advance time forever (until cancelled or :meth:`stop`)."""
        heap = self._heap
        activity = self.activity
        seq = self._seq
        batch: list[asyncio.Future[None] | Ticker] = []
        streak = 0  # advances in a row without a pass through the loop
        while not self._stopped:
            await activity.wait_idle()
            if self._stopped:
                return
            # Callbacks scheduled from other threads (remote Zenoh samples) land before time moves on: the
            # driver gives them passes through the loop while any is on its way (or, not knowing, one pass).
            # So does what does not hold the clock (a progress bar, a signal handler), at least every
            # YIELD_EVERY advances of tickers alone, which pass through the loop no more.
            pending = self.external_pending
            if pending is None or pending() or streak >= YIELD_EVERY:
                streak = 0
                await asyncio.sleep(0)
                if self._stopped:
                    return
                if activity.busy > 0 or (pending is not None and pending()):
                    continue
            while heap and heap[0][2].cancelled():
                heapq.heappop(heap)
            if not heap:
                # Everyone waits on a mailbox and no timer is pending: time can
                # only move if something arrives from outside. Wait for it.
                activity.enter()
                try:
                    await asyncio.sleep(0.001)
                finally:
                    activity.leave()
                continue
            t = heap[0][0]
            self._now = t
            self.advances += 1
            batch.clear()
            direct = True
            while heap and heap[0][0] == t:
                entry = heapq.heappop(heap)[2]
                batch.append(entry)
                if type(entry) is not Ticker:
                    direct = False
            if direct:  # tickers only: call them here, in order
                streak += 1
                for ticker in batch:
                    if not ticker._cancelled:  # type: ignore[union-attr]
                        self._fire(ticker, t)  # type: ignore[arg-type]
                        if not ticker._cancelled:  # type: ignore[union-attr]
                            heapq.heappush(heap, (t + ticker.period_ns, next(seq), ticker))  # type: ignore[union-attr]
                continue
            streak = 0
            loop = asyncio.get_running_loop()
            for entry in batch:  # tasks among them: everything from the loop, in order
                if type(entry) is Ticker:
                    if not entry._cancelled:
                        activity.enter()
                        loop.call_soon(self._fire_soon, entry, t)
                elif not entry.done():  # type: ignore[union-attr]
                    activity.enter()
                    entry.set_result(None)  # type: ignore[union-attr]

    def stop(self) -> None:
        """Stop advancing: sleepers (pending or new) wait until they are cancelled."""
        self._stopped = True
