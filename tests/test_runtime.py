"""The runtime and supervisor: lifecycle, periodic timing, crashes and restarts, policies.

Every test runs the real runtime with a real Zenoh session on loopback.
"""

from __future__ import annotations

import asyncio
import logging
from typing import ClassVar

import pytest
from pydantic import Field

from eaauvs import ActuatorCommand, Agent, Counter, Event, Params, Registry, Runtime
from eaauvs._mission import Mission

from conftest import endpoint

LOG: list[tuple[str, float, str]] = []


class Recorder(Agent):
    """Logs its lifecycle with the simulated time of each call."""

    loop = 10.0

    async def setup(self) -> None:
        LOG.append((self.ctx.name, self.ctx.now(), "setup"))

    def step(self) -> None:
        LOG.append((self.ctx.name, self.ctx.now(), "step"))

    async def teardown(self) -> None:
        LOG.append((self.ctx.name, self.ctx.now(), "teardown"))

    def safe(self) -> None:
        LOG.append((self.ctx.name, self.ctx.now(), "safe"))
        self.ctx.publish("actuator/test", ActuatorCommand(t=self.ctx.now(), value=0.0))


class CrashParams(Params):
    crash_at: float = Field(1.0, description="s")
    crashes: int = Field(100, description="how many times to crash")


CRASHES: dict[str, int] = {}


class Crasher(Agent):
    """Raises at crash_at (and again right after each restart, up to `crashes` times)."""

    Params = CrashParams
    loop = 10.0

    def step(self) -> None:
        p: CrashParams = self.params  # type: ignore[assignment]
        LOG.append((self.ctx.name, self.ctx.now(), "step"))
        if self.ctx.now() >= p.crash_at and CRASHES.get(self.ctx.name, 0) < p.crashes:
            CRASHES[self.ctx.name] = CRASHES.get(self.ctx.name, 0) + 1
            raise ZeroDivisionError("boom")


class SlowStep(Agent):
    """An async step that takes 0.25 s of simulated time on a 0.1 s period."""

    loop = 10.0
    overrun: ClassVar[str] = "skip"  # type: ignore[misc]

    async def step(self) -> None:
        LOG.append((self.ctx.name, self.ctx.now(), "step"))
        await self.ctx.clock.sleep(0.25)


class CatchUp(SlowStep):
    overrun = "catch_up"


class Listener(Agent):
    """Event-driven: counts Counter messages on bench/x."""

    loop = "event"
    got: ClassVar[list[int]] = []

    async def setup(self) -> None:
        self.sub = self.ctx.subscribe("bench/x", Counter)

    async def run(self) -> None:
        async for _key, msg in self.sub:
            Listener.got.append(msg.n)


class Handler(Agent):
    """Event-driven through ctx.handle: logs each Counter on bench/x with the time; raises on n == crash_on."""

    Params = CrashParams
    loop = "event"
    got: ClassVar[list[tuple[int, float]]] = []

    async def setup(self) -> None:
        self.ctx.handle("bench/x", Counter, self._on_counter)

    def _on_counter(self, msg: Counter) -> None:
        Handler.got.append((msg.n, self.ctx.now()))
        if msg.n == int(self.params.crash_at) and CRASHES.get(self.ctx.name, 0) < self.params.crashes:  # type: ignore[attr-defined]
            CRASHES[self.ctx.name] = CRASHES.get(self.ctx.name, 0) + 1
            raise ZeroDivisionError("boom in a handler")

    async def run(self) -> None:
        await self.ctx.serve()


class TwoHandlers(Agent):
    """Handles Counters on bench/x and on bench/y (two handled subscriptions, one agent)."""

    loop = "event"
    got: ClassVar[list[tuple[str, int]]] = []

    async def setup(self) -> None:
        self.ctx.handle("bench/x", Counter, lambda msg: TwoHandlers.got.append(("x", msg.n)))
        self.ctx.handle("bench/y", Counter, lambda msg: TwoHandlers.got.append(("y", msg.n)))

    async def run(self) -> None:
        await self.ctx.serve()


@pytest.fixture
def reg() -> Registry:
    r = Registry.from_entry_points()
    for name, cls in [("recorder", Recorder), ("crasher", Crasher), ("slow", SlowStep), ("catchup", CatchUp),
                      ("listener", Listener), ("handler", Handler), ("two-handlers", TwoHandlers)]:
        r.register("agents", name, cls)
    LOG.clear()
    CRASHES.clear()
    Listener.got = []
    Handler.got = []
    TwoHandlers.got = []
    return r


def mission(agents: list[dict], until: float = 2.0) -> Mission:
    return Mission.model_validate({
        "name": "t", "vehicle": {"type": "idle"}, "clock": {"until": until},
        "network": {"listen": [endpoint()]}, "agents": agents,
    })


def run(m: Mission, reg: Registry, **kw):
    runtime = Runtime(m, reg, **kw)
    return runtime, asyncio.run(runtime.run())


def test_lifecycle_and_periodic_schedule(reg):
    _, result = run(mission([{"type": "recorder", "name": "r"}], until=1.0), reg)
    assert result.status == "succeeded"
    calls = [(what, t) for name, t, what in LOG if name == "r"]
    assert calls[0] == ("setup", 0.0)
    steps = [t for what, t in calls if what == "step"]
    assert steps == pytest.approx([k * 0.1 for k in range(11)], abs=1e-12)  # t0 + k*dt, k = 0..10, until inclusive
    assert [w for w, _ in calls[-2:]] == ["safe", "teardown"]
    assert result.sim_time == 1.0
    assert result.agents[1].steps == 11 and result.deadline_misses == 0


def test_crash_restarts_with_backoff_and_others_keep_running(reg):
    m = mission([{"type": "crasher", "name": "c", "params": {"crash_at": 0.5, "crashes": 3}},
                 {"type": "recorder", "name": "r"}], until=3.0)
    runtime, result = run(m, reg)
    assert result.status == "succeeded"
    c = next(a for a in result.agents if a.name == "c")
    assert c.restarts == 3 and c.state == "stopped" and "ZeroDivisionError: boom" in c.error
    starts = [t for name, t, what in LOG if name == "c" and what == "step"]
    # crashes at 0.5, 0.6 and 0.8: restarts after 0.1, 0.2 and 0.4 s of backoff, each stepping at once
    expected = [k / 10 for k in range(6)] + [0.6, 0.8] + [1.2 + k / 10 for k in range(19)]
    assert starts == pytest.approx(expected)
    r_steps = [t for name, t, what in LOG if name == "r" and what == "step"]
    assert len(r_steps) == 31  # the unrelated agent never missed a step
    assert result.events.get("error") == 3


def test_fail_policy_fails_the_mission_at_the_crash(reg):
    m = mission([{"type": "crasher", "name": "c", "on_crash": "fail", "params": {"crash_at": 0.5}},
                 {"type": "recorder", "name": "r"}], until=3.0)
    _, result = run(m, reg)
    assert result.status == "failed"
    assert result.sim_time == pytest.approx(0.5)
    assert any("agent 'c' crashed: ZeroDivisionError: boom; failing the mission" in r for r in result.reasons)
    assert ("r", 0.5, "safe") in LOG  # the others stopped cleanly, with safe state


def test_ignore_policy_and_max_restarts(reg):
    m = mission([{"type": "crasher", "name": "c", "on_crash": "ignore", "params": {"crash_at": 0.2}},
                 {"type": "crasher", "name": "d", "max_restarts": 2, "params": {"crash_at": 0.2}}], until=3.0)
    _, result = run(m, reg)
    c = next(a for a in result.agents if a.name == "c")
    assert c.state == "crashed" and c.restarts == 0
    assert result.status == "failed"  # d exhausted its 2 restarts
    assert any("'d' crashed" in r and "after 2 restarts" in r for r in result.reasons)


def test_overrun_policies_count_deadline_misses(reg):
    _, result = run(mission([{"type": "slow", "name": "s"}, {"type": "catchup", "name": "k"}], until=1.0), reg)
    s = [t for name, t, what in LOG if name == "s"]
    k = [t for name, t, what in LOG if name == "k"]
    assert s == pytest.approx([0.0, 0.3, 0.6, 0.9])  # skip: realign to the next tick
    assert k == pytest.approx([0.0, 0.25, 0.5, 0.75, 1.0])  # catch up: back to back
    misses = {a.name: a.deadline_misses for a in result.agents}
    assert misses["s"] == 6 and misses["k"] == 4


def test_event_driven_agent_receives_in_order(reg):
    m = mission([{"type": "counter", "name": "p", "params": {"publish": "x"}}, {"type": "listener"}], until=1.0)
    _, result = run(m, reg)
    assert result.status == "succeeded"
    assert Listener.got == list(range(len(Listener.got))) and len(Listener.got) >= 50


def test_handled_messages_arrive_at_their_instant_and_a_handler_crash_restarts_the_agent(reg):
    """ctx.handle on the simulated clock: each message handled at the instant it was published, in order; an
    exception in the handler is the agent's crash (restart with backoff), never the publisher's."""
    m = mission([{"type": "counter", "name": "p", "params": {"publish": "x"}},
                 {"type": "handler", "name": "h", "params": {"crash_at": 5, "crashes": 1}}], until=1.0)
    _, result = run(m, reg)
    assert result.status == "succeeded"
    h = next(a for a in result.agents if a.name == "h")
    p = next(a for a in result.agents if a.name == "p")
    assert h.restarts == 1 and "ZeroDivisionError: boom in a handler" in h.error
    assert p.restarts == 0 and p.state == "stopped"  # the publisher never saw the exception
    ns = [n for n, _ in Handler.got]
    assert ns[:6] == list(range(6))  # up to the crash, every message, in order
    assert ns == sorted(ns) and len(set(ns)) == len(ns)  # after the restart: in order, none twice
    assert ns[6] > 5  # messages published while the agent was down are not handled late
    period = 1.0 / 50.0  # the counter's default rate
    assert all(t == pytest.approx(n * period) for n, t in Handler.got)  # handled at the publishing instant


def test_handled_messages_on_the_wall_clock_go_through_the_agents_own_task(reg):
    m = mission([{"type": "counter", "name": "p", "params": {"publish": "x"}},
                 {"type": "handler", "name": "h", "params": {"crash_at": 10**9}}], until=0.5)
    _, result = run(m, reg, realtime=True)
    assert result.status == "succeeded"
    ns = [n for n, _ in Handler.got]
    assert len(ns) >= 10 and ns == list(range(len(ns)))


@pytest.mark.parametrize("realtime", [False, True], ids=["simulated", "wall"])
def test_an_agent_handles_two_streams_on_either_clock(reg, realtime):
    m = mission([{"type": "counter", "name": "p", "params": {"publish": "x"}},
                 {"type": "counter", "name": "q", "params": {"publish": "y"}},
                 {"type": "two-handlers", "name": "h"}], until=0.5)
    _, result = run(m, reg, realtime=realtime)
    assert result.status == "succeeded"
    for stream in "xy":
        ns = [n for s, n in TwoHandlers.got if s == stream]
        assert len(ns) >= 10 and ns == list(range(len(ns))), stream  # each stream whole and in order


def test_stop_request_ends_at_once_with_safe_state(reg):
    m = mission([{"type": "recorder", "name": "r"}], until=1000.0)
    started = asyncio.Event()
    runtime = Runtime(m, reg, realtime=True, on_started=lambda rt: started.set())

    async def main():
        task = asyncio.create_task(runtime.run())
        await asyncio.wait_for(started.wait(), 10)
        runtime.request_stop("test asked")
        return await asyncio.wait_for(task, 10)  # a 1000 s mission: the stop, not its end, ends it

    result = asyncio.run(main())
    assert result.status == "aborted" and "test asked" in " ".join(result.reasons), result.reasons
    assert [what for _, _, what in LOG[-2:]] == ["safe", "teardown"]


def test_a_raising_on_started_hook_stops_the_run_with_its_exception_and_blames_no_agent(reg, caplog):
    """The hook runs in the task of whichever agent arrives last at the setup barrier; what it raises is the run's
    error: logged as the hook's, the mission stopped at once, the agents stopped cleanly, none crashed."""
    def hook(rt: Runtime) -> None:
        raise LookupError("the hook's own failure")

    m = mission([{"type": "recorder", "name": "r"}, {"type": "recorder", "name": "s"}], until=1000.0)
    runtime = Runtime(m, reg, on_started=hook)
    with caplog.at_level(logging.ERROR, logger="eaauvs.runtime"):
        with pytest.raises(LookupError, match="the hook's own failure"):
            asyncio.run(runtime.run())
    messages = [r.getMessage() for r in caplog.records]
    assert any(msg.startswith("the on_started hook raised LookupError: the hook's own failure") for msg in messages)
    assert not any("crashed" in msg for msg in messages), messages
    for name in runtime.agents:
        stats = runtime.stats(name)
        assert (stats.state, stats.restarts, stats.error) == ("stopped", 0, ""), name
    assert runtime.clock.now() == 0.0  # stopped as it started, not at the end of its 1000 s
    for name in ("r", "s"):
        assert [what for n, _, what in LOG if n == name][-2:] == ["safe", "teardown"]


def test_malformed_agent_is_refused_when_registered():
    from eaauvs._errors import PluginError

    class Loose(Params):
        model_config = {"extra": "allow"}

    class BadAgent(Agent):
        Params = Loose

    r = Registry()
    with pytest.raises(PluginError, match="extra='forbid'"):
        r.register("agents", "bad", BadAgent, "test module")
    r.register("agents", "rec", Recorder, "first place")
    with pytest.raises(PluginError, match="two plug-ins are named 'rec' in agents: first place, and second place"):
        r.register("agents", "rec", Recorder, "second place")
    event_only = type("E", (Agent,), {"loop": "event"})
    with pytest.raises(PluginError, match="does not override run"):
        r.register("agents", "e", event_only)
    assert Event  # the event model is part of the public API
