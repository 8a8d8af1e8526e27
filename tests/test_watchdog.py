"""The watchdogs (eaauvs._watchdog): a loop held on the wall clock, an agent's step overrunning, and a simulated
mission that makes no progress.

Real runtimes, real Zenoh sessions on loopback (a second peer watches what goes over the wire), and a real
``eaauvs run`` process with a plug-in distribution on the path.
"""

from __future__ import annotations

import asyncio
import json
import re
import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, ClassVar, Iterator

import pytest
import zenoh

from eaauvs import Agent, Registry, Runtime
from eaauvs._action import ActionAgent, SetpointRange
from eaauvs._terminal import format_result
from eaauvs._errors import MissionError
from eaauvs._mission import Mission, load_mission

from conftest import endpoint, run_cli
from test_plugins import make_dist

BOUND_S = 0.5  # clock.watchdog.stall_s
MARGIN_S = 0.5  # for detection under a loaded machine (the watchdog polls every BOUND_S / 10)
SLEEP_S = 2.0


class Pusher(ActionAgent):
    """Commands a thrust of 5 N at every fast-loop step."""

    actuators = {"thrust": 0.0}
    units = {"thrust": "N"}

    def setpoint_ranges(self) -> dict[str, SetpointRange]:
        return {}

    def control(self, now: float, dt: float) -> dict[str, float]:
        return {"thrust": 5.0}


class Sleeper(Agent):
    """Blocks the event loop with ``time.sleep`` once, when ``go`` is set; notes when it slept (perf_counter)."""

    loop = 10.0
    go: ClassVar[threading.Event] = threading.Event()
    slept: ClassVar[list[float]] = []

    def step(self) -> None:
        if Sleeper.go.is_set() and not Sleeper.slept:
            t0 = time.perf_counter()
            time.sleep(SLEEP_S)
            Sleeper.slept[:] = [t0, time.perf_counter()]


class Awaiter(Agent):
    """An async step that, once ``go`` is set, awaits 1.5 s of wall time (the loop runs meanwhile)."""

    loop = 10.0
    go: ClassVar[threading.Event] = threading.Event()
    waited: ClassVar[list[float]] = []

    async def step(self) -> None:
        if Awaiter.go.is_set() and not Awaiter.waited:
            t0 = time.perf_counter()
            await asyncio.sleep(1.5)
            Awaiter.waited[:] = [t0, time.perf_counter()]


class HangInSetup(Agent):
    """Its setup awaits an event nobody sets."""

    loop = "slow"

    async def setup(self) -> None:
        await asyncio.Event().wait()

    def step(self) -> None:
        raise AssertionError("never reached")


@pytest.fixture
def reg() -> Registry:
    r = Registry.from_entry_points()
    for name, cls in [("pusher", Pusher), ("sleeper", Sleeper), ("awaiter", Awaiter),
                      ("hang-in-setup", HangInSetup)]:
        r.register("agents", name, cls)
    Sleeper.go.clear()
    Sleeper.slept[:] = []
    Awaiter.go.clear()
    Awaiter.waited[:] = []
    return r


Seen = list[tuple[float, str, dict[str, Any]]]


@contextmanager
def watching(ep: str, on_sample: Callable[[float, str, dict[str, Any]], None]) -> Iterator[Seen]:
    """A peer session connecting to ``ep`` (once the mission listens there) that records every JSON sample under
    ``eaauvs/auv1/`` as (perf_counter, key, payload) and hands each to ``on_sample`` (on a Zenoh thread)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("connect/endpoints", json.dumps([ep]))
    seen: Seen = []

    def on(sample: zenoh.Sample) -> None:
        t = time.perf_counter()
        item = (t, str(sample.key_expr), json.loads(sample.payload.to_bytes()))
        seen.append(item)
        on_sample(*item)

    session = zenoh.open(cfg)
    try:
        sub = session.declare_subscriber("eaauvs/auv1/**", on)
        yield seen
        sub.undeclare()
    finally:
        session.close()


def realtime_mission(ep: str, agents: list[str], until: float = 30.0) -> Mission:
    return Mission.model_validate({
        "name": "w", "vehicle": {"type": "idle"}, "network": {"listen": [ep]},
        "clock": {"mode": "realtime", "until": until, "watchdog": {"stall_s": BOUND_S}},
        "agents": [{"type": a} for a in agents]})


def test_a_loop_held_on_the_wall_clock_puts_the_actuators_safe_names_the_agent_and_gives_control_back(reg):
    ep = endpoint()
    runtime = Runtime(realtime_mission(ep, ["pusher", "sleeper"]), reg)
    loop: list[asyncio.AbstractEventLoop] = []
    stopping = threading.Event()

    def on_sample(t: float, key: str, data: dict[str, Any]) -> None:
        if key.endswith("/actuator/thrust") and data["source"] == "pusher":
            Sleeper.go.set()  # the commands reach us: now block the loop
            if Sleeper.slept and t > Sleeper.slept[1] and not stopping.is_set():
                stopping.set()  # control is back: end the mission
                loop[0].call_soon_threadsafe(runtime.request_stop, "", None)

    runtime.on_started = lambda rt: loop.append(asyncio.get_running_loop())
    with watching(ep, on_sample) as seen:
        result = asyncio.run(runtime.run())
    assert result.status == "succeeded", result.reasons
    assert stopping.is_set() and len(Sleeper.slept) == 2
    t0, t1 = Sleeper.slept
    thrust = [(t, d) for t, k, d in seen if k == "eaauvs/auv1/actuator/thrust"]
    safe = [(t, d) for t, d in thrust if d["source"] == "watchdog"]
    assert safe and all(d["value"] == 0.0 and d["unit"] == "N" for _, d in safe)
    # the actuators go safe once the loop has been held beyond the bound, and stay safe until it is back
    assert t0 + BOUND_S - 0.02 <= safe[0][0] <= t0 + BOUND_S + MARGIN_S, (safe[0][0] - t0)
    assert {d["source"] for t, d in thrust if safe[0][0] <= t <= t1} == {"watchdog"}
    assert len([1 for t, _ in safe if t <= t1]) >= 3  # repeated while the stall lasts
    assert not [t for t, _ in safe if t > t1 + 0.1]  # and no more once it is over
    back = [t for t, d in thrust if t > t1 and d["source"] == "pusher"]
    assert back and back[0] - t1 < 0.5  # control returns at the pusher's next step
    events = [(t, d) for t, k, d in seen if k == "eaauvs/auv1/event/watchdog"]
    assert [d["kind"] for _, d in events] == ["watchdog.loop_stalled", "watchdog.loop_restored"]
    (ts, stalled), (tr, restored) = events
    assert t0 < ts < t1 and stalled["severity"] == "critical" and stalled["data"]["agent"] == "sleeper"
    assert "agent 'sleeper' holds it (in Sleeper.step at tests/test_watchdog.py:" in stalled["text"]
    assert "thrust 0 N" in stalled["text"] and stalled["data"]["actuators"] == {"thrust": 0.0}
    assert tr > t1 and restored["data"]["agent"] == "sleeper"
    assert SLEEP_S - 0.05 <= restored["data"]["stall_s"] <= SLEEP_S + MARGIN_S
    assert f"back after {restored['data']['stall_s']:.2f} s held by agent 'sleeper'" in restored["text"]
    health = [(t, d["state"]) for t, k, d in seen if k == "eaauvs/auv1/health/sleeper"]
    assert [s for t, s in health if t0 < t < t1] == ["stalled"]  # said while the loop is held
    assert [s for t, s in health if t > t1][:1] == ["running"]
    sleeper = next(a for a in result.agents if a.name == "sleeper")
    assert sleeper.stalls == 1 and sleeper.state == "stopped"
    assert len(result.stalls) == 1 and "held by agent 'sleeper'" in result.stalls[0]
    assert f"stall      {result.stalls[0]}" in format_result(result).splitlines()
    assert result.events.get("critical") == 1 and result.events.get("warning") == 1


def test_an_async_step_that_overruns_while_the_loop_runs_is_stalled_until_it_returns(reg):
    ep = endpoint()
    runtime = Runtime(realtime_mission(ep, ["pusher", "awaiter"]), reg)
    loop: list[asyncio.AbstractEventLoop] = []
    stopping = threading.Event()

    def on_sample(t: float, key: str, data: dict[str, Any]) -> None:
        if key.endswith("/actuator/thrust"):
            Awaiter.go.set()
        if data.get("kind") == "watchdog.agent_resumed" and not stopping.is_set():
            stopping.set()
            loop[0].call_soon_threadsafe(runtime.request_stop, "", None)

    runtime.on_started = lambda rt: loop.append(asyncio.get_running_loop())
    with watching(ep, on_sample) as seen:
        result = asyncio.run(runtime.run())
    assert result.status == "succeeded" and stopping.is_set()
    t0, t1 = Awaiter.waited
    events = [(t, d) for t, k, d in seen if k == "eaauvs/auv1/event/watchdog"]
    assert [d["kind"] for _, d in events] == ["watchdog.agent_stalled", "watchdog.agent_resumed"]
    (ts, stalled), (tr, resumed) = events
    assert t0 + BOUND_S - 0.02 <= ts <= t0 + BOUND_S + MARGIN_S and stalled["data"]["agent"] == "awaiter"
    assert "it awaits asyncio's sleep() in Awaiter.step at tests/test_watchdog.py:" in stalled["text"]
    assert "it commands no actuator" in stalled["text"]
    assert tr >= t1 and 1.5 <= resumed["data"]["stall_s"] <= 1.5 + MARGIN_S
    health = [(t, d["state"]) for t, k, d in seen if k == "eaauvs/auv1/health/awaiter"]
    assert "stalled" in [s for t, s in health if ts <= t < t1]
    assert [s for t, s in health if t >= tr][:1] == ["running"]
    # the loop ran all along: the pusher kept commanding, and nothing went to the safe values
    thrust = [d for t, k, d in seen if k == "eaauvs/auv1/actuator/thrust" and t0 < t < t1]
    assert len(thrust) > 20 and {d["source"] for d in thrust} == {"pusher"}
    assert next(a for a in result.agents if a.name == "awaiter").stalls == 1


def test_the_safe_values_are_the_action_agents_then_the_vehicles(reg):
    """The vehicle's own safe values stand for the actuators no action agent declares."""
    from eaauvs._watchdog import safe_outputs

    openrov = reg.get("vehicles", "openrov").obj
    params = openrov.Params.model_validate({})
    vehicle = object.__new__(openrov)
    vehicle.params = params
    outputs = safe_outputs([vehicle])
    assert outputs and all(value == 0.0 for value, _ in outputs.values())
    pusher = object.__new__(Pusher)
    assert safe_outputs([pusher, vehicle])["thrust"] == (0.0, "N")


def sim_mission(ep: str, agents: list[str], no_progress_s: float = 1.0, until: float = 600.0) -> Mission:
    return Mission.model_validate({
        "name": "s", "vehicle": {"type": "idle"}, "network": {"listen": [ep]},
        "clock": {"until": until, "watchdog": {"no_progress_s": no_progress_s}},
        "agents": [{"type": "counter"}, *({"type": a} for a in agents)]})


def test_a_simulated_mission_stuck_in_setup_fails_naming_the_agent(reg):
    result = asyncio.run(Runtime(sim_mission(endpoint(), ["hang-in-setup"]), reg).run())
    assert result.status == "failed"
    assert result.wall_time >= 1.0  # not before the configured no-progress time
    assert result.sim_time == 0.0
    (reason,) = result.reasons
    assert reason.startswith("simulated time has not advanced for 1.0 s of wall time (at t = 0.00 s; "
                             "clock.watchdog.no_progress_s: 1): 'hang-in-setup' is not waiting on the clock: ")
    assert ("agent 'hang-in-setup' awaits asyncio's Event.wait() in HangInSetup.setup at "
            "tests/test_watchdog.py:") in reason
    stuck = next(a for a in result.agents if a.name == "hang-in-setup")
    assert stuck.state == "stalled" and stuck.stalls == 1
    assert result.events.get("critical") == 1


FOREVER = '''
import asyncio
from eaauvs import Agent


class Forever(Agent):
    """From t = 1 s, awaits a future that never completes."""

    loop = "slow"

    async def step(self):
        if self.ctx.now() >= 1.0:
            await asyncio.get_running_loop().create_future()
'''


def test_eaauvs_run_fails_a_simulated_mission_that_makes_no_progress_naming_the_agent(tmp_path):
    env = make_dist(tmp_path / "site", "[eaauvs.agents]\nforever = myplug:Forever\n", FOREVER)
    mission = tmp_path / "m.yaml"
    mission.write_text(f"name: stuck\nvehicle: {{type: idle}}\n"
                       "clock: {until: 600, watchdog: {no_progress_s: 1}}\n"
                       f"network: {{listen: ['{endpoint()}']}}\n"
                       "agents:\n  - {type: counter}\n  - {type: forever}\n")
    record = tmp_path / "stuck.mcap"
    proc = run_cli("run", str(mission), "--no-progress", "--record", str(record), env=env)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    out = proc.stdout
    assert "mission    stuck: FAILED" in out
    assert ("reason     simulated time has not advanced for 1.0 s of wall time (at t = 1.00 s; "
            "clock.watchdog.no_progress_s: 1): 'forever' is not waiting on the clock: agent 'forever' awaits a "
            "Future in Forever.step at myplug/__init__.py:13") in out
    wall = float(re.search(r"simulated in ([0-9.]+) s wall", out).group(1))
    assert wall >= 1.0  # not before the configured no-progress time
    from eaauvs._recording import read_json

    health = [d["state"] for _, _, d in read_json(record, ["eaauvs/auv1/health/forever"])]
    assert health[-1] == "stalled" and "stalled" not in health[:-1]
    events = [d for _, _, d in read_json(record, ["eaauvs/auv1/event/watchdog"])]
    assert [e["kind"] for e in events] == ["watchdog.no_progress"] and events[0]["data"]["agents"] == ["forever"]


def test_a_mission_that_waits_on_the_clock_is_never_stopped(reg):
    """Quiet when all is well: 60 s of simulated time with a 0.1 s no-progress bound, no watchdog event."""
    m = sim_mission(endpoint(), [], no_progress_s=0.1, until=60.0)
    result = asyncio.run(Runtime(m, reg).run())
    assert result.status == "succeeded" and result.events == {} and result.stalls == []


def test_the_bounds_are_checked_with_a_sentence(tmp_path, reg):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: b\nvehicle: {type: idle}\nclock: {watchdog: {stall_s: 0, no_progress: 3}}\n")
    with pytest.raises(MissionError) as err:
        load_mission(bad, reg)
    text = "\n".join(err.value.problems)
    assert "clock.watchdog.stall_s: must be at least 0.01, got 0" in text
    assert "clock.watchdog.no_progress: unknown field 'no_progress'; expected one of: stall_s, no_progress_s" in text
