"""The representation database: queries, validity, stale writes, bounded memory, replication."""

from __future__ import annotations

import asyncio
import json

import pytest

from eaauvs import AcquisitionContext, Representation, Validity
from eaauvs._bus import Bus
from eaauvs._clock import SimClock
from eaauvs._mission import NetworkSpec
from eaauvs._network import open_session
from eaauvs._representations import RepresentationDB

from conftest import endpoint

ROOT = "eaauvs/v"


def rep(kind: str, source: str, stamp: float, seq: int, confidence: float = 0.9, **value) -> Representation:
    return Representation(kind=kind, source=source, stamp=stamp, seq=seq, value=value or {"x": stamp},
                          confidence=confidence, context=AcquisitionContext(stamp=stamp, depth=1.0))


def with_db(body, **kw):
    async def main():
        clock = SimClock()
        bus = Bus(None, clock, event_key=f"{ROOT}/event/bus")
        db = RepresentationDB(bus, clock, ROOT, **kw)
        return body(bus, clock, db)
    return asyncio.run(main())


def put(bus: Bus, r: Representation) -> None:
    bus.publish(f"{ROOT}/rep/{r.kind}/{r.source}", r)


def test_latest_best_window_and_sources():
    def body(bus, clock, db):
        put(bus, rep("depth", "a", 1.0, 0, 0.9))
        put(bus, rep("depth", "b", 2.0, 0, 0.5))
        put(bus, rep("depth", "a", 3.0, 1, 0.9))
        put(bus, rep("heading", "c", 3.0, 0))
        clock._now = 3_000_000_000  # the test stands in for the driver: time is 3 s
        assert db.latest("depth").source == "a" and db.latest("depth").stamp == 3.0
        assert db.latest("depth", "b").stamp == 2.0
        assert db.best("depth").source == "a"
        assert db.sources("depth") == ["a", "b"] and db.kinds() == ["depth", "heading"]
        assert [(r.source, r.stamp) for r in db.window("depth", 1.5, 3.0)] == [("b", 2.0), ("a", 3.0)]
        assert db.best("depth", max_age=0.5).stamp == 3.0
        clock._now = 10_000_000_000
        assert db.best("depth", max_age=5.0) is None
        # freshness: an older but more confident source loses to a fresher one past a half-life or two
        put(bus, rep("depth", "b", 10.0, 1, 0.5))
        assert db.best("depth").source == "b"
        assert db.score(db.latest("depth", "a")) == pytest.approx(0.9 * 0.5 ** 7)
    with_db(body)


def test_invalidation_by_source_and_kind_and_restore():
    def body(bus, clock, db):
        put(bus, rep("depth", "a", 1.0, 0, 0.9))
        put(bus, rep("depth", "b", 1.0, 0, 0.4))
        changes = db.watch("depth")
        db.invalidate(source="a", reason="stuck for 2 s", by="diagnostic")
        latest_a = db.latest("depth", "a")
        assert latest_a.valid is False and latest_a.reason == "stuck for 2 s"
        assert db.best("depth").source == "b"
        assert db.latest("depth", valid_only=True).source == "b"
        put(bus, rep("depth", "a", 2.0, 1, 0.9))  # new data from an invalidated source stays invalid
        assert changes.drain()[0].valid is False
        db.invalidate(kind="depth", reason="all depth suspect", by="diagnostic")
        assert db.best("depth") is None
        db.restore(kind="depth", reason="ok", by="diagnostic")
        db.restore(source="a", reason="recovered", by="diagnostic")
        assert db.best("depth").source == "a" and db.latest("depth").valid
    with_db(body)


def test_older_writes_are_ignored():
    def body(bus, clock, db):
        put(bus, rep("depth", "a", 5.0, 3))
        put(bus, rep("depth", "a", 4.0, 9))
        put(bus, rep("depth", "a", 5.0, 3))
        put(bus, rep("depth", "a", 5.0, 4))
        assert db.latest("depth").seq == 4 and db.stats.stale_ignored == 2 and db.stats.written == 2
    with_db(body)


def test_memory_stays_bounded():
    def body(bus, clock, db):
        for i in range(20_000):
            put(bus, rep("depth", f"s{i % 40}", float(i), i))
        assert len(db) <= 16 * 32  # at most 16 streams of 32 kept
        assert db.stats.evicted_streams > 0 and len(db.sources("depth")) <= 16
        assert db.latest("depth").stamp == 19_999.0
    with_db(body, history=32, max_streams=16)


def test_a_remote_replica_sees_the_same_representations():
    """Two sessions (as two processes would): the second replica is fed from rep/** over Zenoh."""
    ep = endpoint()

    async def main():
        a = open_session(NetworkSpec(listen=[ep]))
        b = open_session(NetworkSpec(listen=[], connect=[ep]))
        try:
            clock = SimClock()
            bus_a = Bus(a, clock, event_key=f"{ROOT}/event/bus")
            bus_b = Bus(b, clock, event_key=f"{ROOT}/event/bus")
            db_b = RepresentationDB(bus_b, clock, ROOT)
            changes = db_b.watch()
            assert await bus_a.wait_remote_subscriber(f"{ROOT}/rep/depth/a", Representation, 10)
            assert await bus_a.wait_remote_subscriber(f"{ROOT}/validity", Validity, 10)
            validity = bus_b.subscribe(f"{ROOT}/validity", Validity)
            for i in range(10):
                put(bus_a, rep("depth", "a", float(i), i, depth=float(i)))
            stamps = [(await asyncio.wait_for(changes.get(), 10)).stamp for _ in range(10)]
            assert stamps == [float(i) for i in range(10)]
            RepresentationDB(bus_a, clock, ROOT).invalidate(source="a", reason="test", by="t")
            await asyncio.wait_for(validity.get(), 10)
            assert db_b.latest("depth").value == {"depth": 9.0} and db_b.latest("depth").reason == "test"
            bus_a.close()
            bus_b.close()
        finally:
            a.close()
            b.close()
    asyncio.run(main())


def test_confidence_is_checked():
    with pytest.raises(ValueError):
        rep("depth", "a", 1.0, 0, confidence=1.5)
    with pytest.raises(ValueError):
        rep("depth", "a", float("nan"), 0)
    assert json.loads(rep("depth", "a", 1.0, 0).model_dump_json())["context"]["depth"] == 1.0


def test_bracket_gives_what_window_and_interpolate_give():
    """The diagnostic's internal-coupling check reads the perception at t_for from RepresentationDB.bracket; over
    three sources at different rates, with invalid samples, a missing field and an invalidation rule, it gives
    the value interpolate() gives on the whole window, for every t_for."""
    import math
    import random

    from agents.diagnostic.values import getter, interpolate, interpolate_between

    def body(bus, clock, db):
        rnd = random.Random(4)
        seqs = {"a": 0, "b": 0, "c": 0}
        for k in range(400):
            t = round(k * 0.01, 6)
            for source, every in (("a", 1), ("b", 3), ("c", 7)):
                if k % every:
                    continue
                value = {"x": math.sin(t) + rnd.gauss(0.0, 0.01)} if rnd.random() > 0.1 else {"y": 1.0}
                r = rep("depth", source, t, seqs[source], **value)
                if rnd.random() < 0.05:
                    r = r.model_copy(update={"valid": False, "reason": "test"})
                put(bus, r)
                seqs[source] += 1
        db.invalidate(reason="test", by="test", kind="depth", source="c")
        read = getter("x")
        found = 0
        for k in range(200):
            t_for = rnd.uniform(0.0, 4.2)
            now = min(4.0, t_for + rnd.uniform(0.0, 0.5))
            reps = db.window("depth", t_for - 1.0, now)
            samples = [(r.stamp, v) for r in reps if r.valid for v in (read(r.value),) if v is not None]
            before, after = db.bracket("depth", t_for, t_for - 1.0, now, read)
            value = interpolate_between(before, after, t_for)
            assert value == interpolate(samples, t_for), (t_for, now)
            found += value is not None
        assert found > 150  # most instants have a perception to compare with
    with_db(body)
