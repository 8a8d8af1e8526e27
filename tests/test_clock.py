"""The simulated clock's tickers: the same instants and the same order as sleeping tasks, without the tasks.

The runtime runs every periodic agent with a synchronous step on a ticker (``SimClock.every``); these tests
hold a ticker to what a task sleeping on the clock does, on the real event loop.
"""

from __future__ import annotations

import asyncio
import logging

import pytest

from eaauvs._clock import YIELD_EVERY, SimClock, Ticker
from eaauvs._event_loop import run
from eaauvs._mailbox import Mailbox

MS = 1_000_000


async def _sleeper(clock: SimClock, name: str, period: int, until: int, log: list) -> None:
    """A periodic participant as the runtime's loop was: step at t0 + k*period, sleeping between."""
    try:
        k = 0
        while k * period <= until:
            if clock.now_ns() < k * period:
                await clock.sleep_until_ns(k * period)
            log.append((clock.now_ns(), name))
            k += 1
    finally:
        clock.activity.leave()


async def _ticked(clock: SimClock, name: str, period: int, log: list) -> None:
    """The same participant as the runtime now runs it: the first step in its task, then a ticker."""
    log.append((clock.now_ns(), name))
    ticker = clock.every(period, period, lambda t: log.append((t, name)))
    clock.activity.leave()
    try:
        await asyncio.Event().wait()
    finally:
        ticker.cancel()


async def _past(clock: SimClock, t_ns: int) -> None:
    """Return once the clock has advanced past ``t_ns``: everything due at or before it has run (a one-shot
    ticker 1 ns later says so)."""
    passed = asyncio.Event()

    def fire(t: int) -> None:
        sentinel.cancel()
        passed.set()

    sentinel = clock.every(t_ns + 1, 1, fire)
    await asyncio.wait_for(passed.wait(), 30)  # (a clock that stops advancing fails the test)


async def _schedule(kinds: list[tuple[str, int, str]], until: int) -> list[tuple[int, str]]:
    """Run participants (kind 'task' or 'ticker', period, name) on one clock past ``until``; their log."""
    clock = SimClock()
    log: list[tuple[int, str]] = []
    tasks = []
    for kind, period, name in kinds:
        clock.activity.enter()
        tasks.append(asyncio.ensure_future(_sleeper(clock, name, period, 2 * until, log) if kind == "task"
                                           else _ticked(clock, name, period, log)))
    driver = asyncio.ensure_future(clock.drive())
    await _past(clock, until)
    clock.stop()
    for t in tasks:
        t.cancel()
    driver.cancel()
    await asyncio.gather(*tasks, driver, return_exceptions=True)
    return [e for e in log if e[0] <= until]


@pytest.mark.parametrize("kinds", [
    ["ticker", "ticker", "ticker"],
    ["task", "ticker", "task", "ticker"],
    ["ticker", "task", "ticker", "task"],
])
def test_tickers_step_at_the_instants_and_in_the_order_sleeping_tasks_do(kinds: list[str]) -> None:
    periods = [50 * MS, 50 * MS, 20 * MS, 250 * MS]
    spec = [(k, periods[i % 4], f"a{i}") for i, k in enumerate(kinds)]
    got = run(_schedule(spec, 1000 * MS))
    want = run(_schedule([("task", p, n) for _, p, n in spec], 1000 * MS))
    assert got == want
    assert len(got) == sum(1000 // (p // MS) + 1 for _, p, _ in spec)
    assert got[:len(spec)] == [(0, n) for _, _, n in spec]  # at t = 0 in request order


def test_what_a_ticker_wakes_runs_after_every_ticker_of_the_instant() -> None:
    async def main() -> list[tuple[int, str]]:
        clock = SimClock()
        log: list[tuple[int, str]] = []
        box: Mailbox[int] = Mailbox(clock.activity, 8)

        async def listener() -> None:  # an event-driven agent, woken through its mailbox
            try:
                while True:
                    n = await box.get()
                    log.append((clock.now_ns(), f"got {n}"))
            finally:
                clock.activity.leave()

        clock.activity.enter()
        task = asyncio.ensure_future(listener())
        clock.every(10 * MS, 10 * MS, lambda t: (log.append((t, "A")), box.put(t)))
        clock.every(10 * MS, 10 * MS, lambda t: log.append((t, "B")))
        driver = asyncio.ensure_future(clock.drive())
        await _past(clock, 30 * MS)
        clock.stop()
        for t in (task, driver):
            t.cancel()
        await asyncio.gather(task, driver, return_exceptions=True)
        return log

    log = run(main())
    assert log[:6] == [(10 * MS, "A"), (10 * MS, "B"), (10 * MS, f"got {10 * MS}"),
                       (20 * MS, "A"), (20 * MS, "B"), (20 * MS, f"got {20 * MS}")]


def test_a_ticker_that_raises_is_cancelled_and_logged_and_the_others_go_on(caplog) -> None:
    async def main() -> tuple[list[int], list[int], Ticker]:
        clock = SimClock()
        good: list[int] = []
        bad: list[int] = []

        def boom(t: int) -> None:
            bad.append(t)
            if t >= 30 * MS:
                raise ZeroDivisionError("boom")

        broken = clock.every(10 * MS, 10 * MS, boom)
        clock.every(10 * MS, 10 * MS, good.append)
        driver = asyncio.ensure_future(clock.drive())
        await _past(clock, 100 * MS)
        clock.stop()
        driver.cancel()
        await asyncio.gather(driver, return_exceptions=True)
        return good, bad, broken

    with caplog.at_level(logging.ERROR, logger="eaauvs.clock"):
        good, bad, broken = run(main())
    assert bad == [10 * MS, 20 * MS, 30 * MS] and broken.cancelled()
    assert good[:10] == [k * 10 * MS for k in range(1, 11)]
    assert "raised at t = 30000000 ns; it is cancelled" in caplog.text


def test_the_loop_gets_a_pass_while_only_tickers_advance() -> None:
    """What does not hold the clock (a progress bar) still runs, within YIELD_EVERY advances."""
    async def main() -> list[int]:
        clock = SimClock()
        clock.external_pending = lambda: False  # nothing from outside: no pass for that reason
        seen: list[int] = []
        enough = asyncio.Event()
        loop = asyncio.get_running_loop()

        def look() -> None:  # a loop callback that holds nothing, as a progress bar's
            seen.append(clock.advances)
            if len(seen) == 6:
                enough.set()
            else:
                loop.call_soon(look)

        clock.every(MS, MS, lambda t: None)
        driver = asyncio.ensure_future(clock.drive())
        loop.call_soon(look)
        await asyncio.wait_for(enough.wait(), 30)
        clock.stop()
        driver.cancel()
        await asyncio.gather(driver, return_exceptions=True)
        return seen

    seen = run(main())
    gaps = [b - a for a, b in zip(seen, seen[1:])]
    assert all(0 < g <= YIELD_EVERY + 1 for g in gaps), seen


def test_a_ticker_needs_a_period() -> None:
    with pytest.raises(ValueError, match="at least one nanosecond"):
        SimClock().every(0, 0, lambda t: None)
