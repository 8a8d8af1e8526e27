"""The bus: typed, ordered in-process delivery; remote delivery over real Zenoh; malformed payloads."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import threading

import pytest
import zenoh

from eaauvs import Event, Mission, Registry, Runtime
from eaauvs._bus import Bus
from eaauvs._clock import SimClock, WallClock
from eaauvs._errors import BusError
from eaauvs._messages import Counter, ScalarSample, Truth
from eaauvs._mission import NetworkSpec
from eaauvs._network import open_session

from conftest import REPO, endpoint


def raw_session(listen=(), connect=()) -> zenoh.Session:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return zenoh.open(cfg)


def test_in_process_delivery_is_ordered_typed_and_bounded():
    async def main():
        session = open_session(NetworkSpec(listen=[endpoint()]))
        try:
            clock = SimClock()
            bus = Bus(session, clock, event_key="eaauvs/t/event/bus")
            every = bus.subscribe("eaauvs/t/bench/**", Counter, maxlen=10_000)
            small = bus.subscribe("eaauvs/t/bench/a", Counter, maxlen=5)
            samples = bus.subscribe("eaauvs/t/bench/a", ScalarSample)
            seen: list[int] = []
            bus.subscribe("eaauvs/t/bench/*", Counter, callback=lambda key, msg: seen.append(msg.n))
            for n in range(1000):
                bus.publish(f"eaauvs/t/bench/{'a' if n % 2 else 'b'}", Counter(t=0.0, n=n))
            got = [m.n for _, m in every.drain()]
            assert got == list(range(1000)) and seen == got
            assert [m.n for _, m in small.drain()] == [991, 993, 995, 997, 999] and small.dropped == 495
            assert samples.drain() == [] and bus.stats.type_mismatch == 500
            assert small.latest.n == 999 and small.latest_key == "eaauvs/t/bench/a"
            newest = bus.subscribe("eaauvs/t/bench/b", Counter, latest_only=True)  # a plant's commands
            bus.publish("eaauvs/t/bench/b", Counter(t=0.0, n=1000))
            bus.publish("eaauvs/t/bench/b", Counter(t=0.0, n=1002))
            assert newest.latest.n == 1002 and newest.mailbox is None and newest.drain() == []
            with pytest.raises(BusError, match="no mailbox"):
                await newest.get()
            with pytest.raises(BusError, match="latest-only"):
                bus.subscribe("eaauvs/t/bench/b", Counter, latest_only=True, callback=lambda k, m: None)
            with pytest.raises(BusError, match="no wildcards"):
                bus.publish("eaauvs/t/bench/*", Counter(t=0.0, n=0))
            with pytest.raises(BusError, match="not a valid key expression"):
                bus.subscribe("eaauvs//x", Counter)
            bus.close()
        finally:
            session.close()
    asyncio.run(main())


def test_mailbox_get_does_not_hold_simulated_time_back():
    """A task waiting on an empty mailbox lets the simulated clock advance."""
    async def main():
        clock = SimClock()
        bus = Bus(None, clock, event_key="eaauvs/t/event/bus")
        sub = bus.subscribe("eaauvs/t/bench/x", Counter)
        received: list[tuple[float, int]] = []

        async def consumer():
            try:
                async for _, msg in sub:
                    received.append((clock.now(), msg.n))
            finally:
                clock.activity.leave()

        async def producer():
            try:
                for n in range(5):
                    await clock.sleep_until(n * 2.0)
                    bus.publish("eaauvs/t/bench/x", Counter(t=clock.now(), n=n))
                await clock.sleep_until(100.0)
            finally:
                clock.activity.leave()
        clock.activity.enter()
        clock.activity.enter()
        async with asyncio.TaskGroup() as tg:
            tg.create_task(clock.drive())
            c = tg.create_task(consumer())
            p = tg.create_task(producer())
            await p
            clock.stop()
            c.cancel()
        return received
    assert asyncio.run(main()) == [(0.0, 0), (2.0, 1), (4.0, 2), (6.0, 3), (8.0, 4)]


def test_bus_across_two_processes():
    ep = endpoint()

    async def main():
        session = open_session(NetworkSpec(listen=[ep]))
        peer = subprocess.Popen([sys.executable, str(REPO / "tests" / "peer_echo.py"), ep],
                                stdout=subprocess.PIPE, text=True)
        ok = False
        try:
            assert peer.stdout.readline().strip() == "ready"
            bus = Bus(session, WallClock(), event_key="eaauvs/t/event/bus")
            pong = bus.subscribe("eaauvs/t/bench/pong", Counter, maxlen=4096)
            assert await bus.wait_remote_subscriber("eaauvs/t/bench/ping", Counter, timeout=10)
            for n in range(200):
                bus.publish("eaauvs/t/bench/ping", Counter(t=float(n), n=n))
                _, back = await asyncio.wait_for(pong.get(), 10)
                assert back.n == n and back.t == float(n) and isinstance(back, Counter)
            bus.publish("eaauvs/t/bench/ping", Counter(t=0.0, n=-1))
            ok = True
            assert bus.stats.remote_sent == 201 and bus.stats.remote_received >= 200
            bus.close()
        finally:
            session.close()
            if peer.poll() is None and not ok:
                peer.kill()
        assert peer.wait(timeout=10) == 0
        peer.stdout.close()
    asyncio.run(main())


def test_malformed_payload_is_dropped_counted_and_reported(registry: Registry):
    """Garbage from a remote peer never reaches the agent, which keeps working; decoding is strict (a number
    given as a string or a boolean is malformed, not coerced). The mission declares that another process
    publishes its sensor samples, as a hardware driver would."""
    ep = endpoint()
    mission = Mission.model_validate({
        "name": "t", "vehicle": {"type": "idle"}, "clock": {"mode": "realtime", "until": 60},
        "network": {"listen": [ep], "accept_remote": ["sensor/**"]},
        "agents": [{"type": "depth-from-pressure", "name": "depth"}]})
    started = threading.Event()
    runtime = Runtime(mission, registry, on_started=lambda rt: started.set())
    events: list[dict] = []
    got_event = threading.Event()
    matched = threading.Event()

    def on_event(sample: zenoh.Sample) -> None:
        events.append(json.loads(sample.payload.to_bytes()))
        got_event.set()

    async def main():
        loop = asyncio.get_running_loop()
        task = asyncio.create_task(runtime.run())
        assert await loop.run_in_executor(None, started.wait, 10)
        depths = runtime.reps.watch("depth")
        raw = raw_session(connect=[ep])
        try:
            ev_sub = raw.declare_subscriber("eaauvs/auv1/event/**", on_event)
            pub = raw.declare_publisher("eaauvs/auv1/sensor/pressure")
            listener = pub.declare_matching_listener(lambda st: st.matching and matched.set())
            if pub.matching_status.matching:
                matched.set()
            assert await loop.run_in_executor(None, matched.wait, 10)
            assert await runtime.bus.wait_remote_subscriber("eaauvs/auv1/event/bus", Event, 10)
            pub.put(b"{not json")
            pub.put(json.dumps({"t": 1.0, "pressure": "deep"}))
            pub.put(json.dumps({"t": 1.0, "pressure": "101325.0"}))
            pub.put(json.dumps({"t": 1.0, "pressure": True}))
            pub.put(json.dumps({"t": 1.0, "pressure": 101325.0 + 1025 * 9.81 * 7.0}))
            rep = await asyncio.wait_for(depths.get(), 10)
            assert await loop.run_in_executor(None, got_event.wait, 10)
            for thing in (listener, ev_sub, pub):
                thing.undeclare()
        finally:
            raw.close()
        runtime.request_stop(status=None)
        result = await task
        return rep, result
    rep, result = asyncio.run(main())
    # the agent integrates EOS-80 density over the column: 7 m at 1025 kg/m^3 is 6.987 m in 10 degC sea water
    assert rep.value["depth"] == pytest.approx(7.0 * 1025 / 1026.95, abs=2e-3)
    assert runtime.bus.stats.malformed == {"eaauvs/auv1/sensor/pressure": 4}
    assert events[0]["kind"] == "bus.malformed_payload" and "sensor/pressure" in events[0]["text"]
    assert result.status == "succeeded"
    assert next(a for a in result.agents if a.name == "depth").restarts == 0


@pytest.mark.mission
def test_a_live_mission_is_visible_to_a_remote_participant():
    """Any Zenoh client sees typed truth and representations of a running mission."""
    ep = endpoint()
    proc = subprocess.Popen([sys.executable, "-m", "eaauvs", "run", "missions/default.yaml", "--realtime",
                             "--until", "60", "--listen", ep, "--no-progress"], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "started" in proc.stderr.readline()

        async def main():
            session = open_session(NetworkSpec(listen=[], connect=[ep]))
            try:
                bus = Bus(session, WallClock(), event_key="eaauvs/console/event/bus")
                truth = bus.subscribe("eaauvs/rov1/truth", Truth)
                _, first = await asyncio.wait_for(truth.get(), 10)
                _, second = await asyncio.wait_for(truth.get(), 10)
                bus.close()
                return first, second
            finally:
                session.close()
        first, second = asyncio.run(main())
        assert isinstance(first, Truth) and second.t > first.t
    finally:
        proc.send_signal(__import__("signal").SIGINT)
        proc.communicate(timeout=10)


def test_a_recording_names_the_session_each_remote_sample_came_from(tmp_path):
    """A console's or replica's recording keeps a vehicle's samples on channels marked with the vehicle's
    Zenoh session id (its bus names itself as the source of every put); its own messages carry no origin."""
    from eaauvs._recording import Recorder, iter_messages

    ep = endpoint()

    async def main():
        a = open_session(NetworkSpec(listen=[ep]))
        b = open_session(NetworkSpec(listen=[], connect=[ep]))
        recorder = Recorder(tmp_path / "b.mcap")
        try:
            bus_a = Bus(a, WallClock(), event_key="eaauvs/t/event/bus")
            bus_b = Bus(b, WallClock(), event_key="eaauvs/t/event/bus", recorder=recorder)
            got = bus_b.subscribe("eaauvs/t/bench/ping", Counter)
            assert await bus_a.wait_remote_subscriber("eaauvs/t/bench/ping", Counter, 10)
            for n in range(3):
                bus_a.publish("eaauvs/t/bench/ping", Counter(t=float(n), n=n))
                await asyncio.wait_for(got.get(), 10)
            bus_b.publish("eaauvs/t/bench/own", Counter(t=0.0, n=7))
            bus_a.close()
            bus_b.close()
            return str(a.zid())
        finally:
            recorder.close()
            b.close()
            a.close()
    zid = asyncio.run(main())
    origins = [(m.topic, m.origin) for m in iter_messages(tmp_path / "b.mcap")]
    assert origins == [("eaauvs/t/bench/ping", f"remote:{zid}")] * 3 + [("eaauvs/t/bench/own", "")]


@pytest.mark.parametrize("path", ["local", "remote"])
def test_local_and_remote_samples_are_delivered_alike(path: str):
    """One delivery for both paths: the same subscriptions see the same things whether the message was
    published in this process or came from a remote peer's bus: each key's messages in order, a callback's
    exception counted and kept from the publisher and from the other subscribers, ``latest`` and
    ``latest_key``, a stream's newest messages kept when its mailbox is full, a lossless mailbox that refuses
    the newest and reports each refusal as a ``bus.overflow`` event."""
    from eaauvs._messages import Control

    async def main():
        ep = endpoint()
        a = open_session(NetworkSpec(listen=[ep]))
        b = open_session(NetworkSpec(listen=[], connect=[ep])) if path == "remote" else None
        try:
            clock = WallClock()
            sender = Bus(a, clock, event_key="eaauvs/t/event/bus")
            receiver = Bus(b, clock, event_key="eaauvs/r/event/bus") if b is not None else sender
            called: list[int] = []
            last_called, overflowed = asyncio.Event(), asyncio.Event()
            overflows: list[Event] = []

            def callback(key: str, msg: Counter) -> None:
                if msg.n == 9:
                    last_called.set()
                if msg.n == 3:
                    raise RuntimeError("a subscriber's bug")
                called.append(msg.n)

            def on_bus_event(key: str, msg: Event) -> None:
                overflows.append(msg)
                if len(overflows) == 2:
                    overflowed.set()

            # one pattern and model: on the remote path one Zenoh subscriber feeds all three, in this order
            every = receiver.subscribe("eaauvs/t/bench/*", Counter, maxlen=100)
            newest = receiver.subscribe("eaauvs/t/bench/*", Counter, maxlen=2)
            latest = receiver.subscribe("eaauvs/t/bench/*", Counter, latest_only=True)
            receiver.subscribe("eaauvs/t/bench/a", Counter, callback=callback)
            commands = receiver.subscribe("eaauvs/t/control/x", Control, maxlen=3)  # a lossless category
            receiver.subscribe(receiver.event_key, Event, callback=on_bus_event, remote=False)
            assert commands.mailbox is not None and commands.mailbox._lossless
            if b is not None:
                for key, model in (("eaauvs/t/bench/a", Counter), ("eaauvs/t/bench/b", Counter),
                                   ("eaauvs/t/control/x", Control)):
                    assert await sender.wait_remote_subscriber(key, model, 10)
            for n in range(10):
                sender.publish(f"eaauvs/t/bench/{'a' if n % 2 else 'b'}", Counter(t=float(n), n=n))
            for n in range(5):
                sender.publish("eaauvs/t/control/x", Control(t=float(n), agent=f"a{n}", action="inhibit"))
            got = [(await asyncio.wait_for(every.get(), 10))[1].n for _ in range(10)]
            await asyncio.wait_for(last_called.wait(), 10)
            await asyncio.wait_for(overflowed.wait(), 10)
            result = {
                "per key": sorted(got, key=lambda n: n % 2) if b is not None else got,
                "newest": [m.n for _, m in newest.drain()], "newest dropped": newest.dropped,
                "latest": (latest.latest.n, latest.latest_key), "called": called,
                "callback errors": receiver.stats.callback_errors,
                "commands": [m.agent for _, m in commands.drain()], "refused": commands.dropped,
                "overflow events": [(e.kind, "eaauvs/t/control/x" in e.text) for e in overflows],
            }
            if b is not None:
                receiver.close()
            sender.close()
            return result
        finally:
            if b is not None:
                b.close()
            a.close()

    result = asyncio.run(main())
    per_key = [0, 2, 4, 6, 8, 1, 3, 5, 7, 9]  # the remote path keeps each key's order (Zenoh's, per publisher)
    assert result == {
        "per key": list(range(10)) if path == "local" else per_key,
        "newest": [8, 9], "newest dropped": 8, "latest": (9, "eaauvs/t/bench/a"), "called": [1, 5, 7, 9],
        "callback errors": 1, "commands": ["a0", "a1", "a2"], "refused": 2,
        "overflow events": [("bus.overflow", True)] * 2,
    }
