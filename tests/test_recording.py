"""Tests for eaauvs._recording (real MCAP files under tmp_path)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader
from pydantic import BaseModel, ConfigDict

from eaauvs._recording import (
    Recorder,
    RecordingClosed,
    RecordingError,
    format_summary,
    iter_messages,
    read_json,
    summarize,
)


class Pressure(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    depth_m: float
    pressure_pa: float
    sensor: str = "bar30"


class Heading(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    yaw_deg: float
    fix: bool


def name(model: type) -> str:
    return f"{model.__module__}.{model.__qualname__}"


TOPICS: list[tuple[str, type[BaseModel]]] = [
    ("eaauvs/auv1/rep/depth/pressure", Pressure),
    ("eaauvs/auv2/rep/depth/pressure", Pressure),
    ("eaauvs/auv1/rep/nav/heading", Heading),
    ("eaauvs/auv1/rep/nav/heading_raw", Heading),
]

Expected = list[tuple[str, int, int, bytes, str]]


def payload(model: type[BaseModel], i: int) -> bytes:
    if model is Pressure:
        return Pressure(depth_m=i * 0.01, pressure_pa=101325.0 + i).model_dump_json().encode()
    return Heading(yaw_deg=(i * 7) % 360, fix=i % 3 == 0).model_dump_json().encode()


def record(path: Path, n: int = 3000, chunk_size: int = 1024 * 1024, **kw: object) -> Expected:
    """Write n messages round-robin-ish over TOPICS; return what was written."""
    expected: Expected = []
    seqs = {t: 0 for t, _ in TOPICS}
    with Recorder(path, chunk_size=chunk_size, **kw) as rec:  # type: ignore[arg-type]
        for i in range(n):
            topic, model = TOPICS[(i * 7 + i // 5) % len(TOPICS)]
            data = payload(model, i)
            t = 1_700_000_000_000_000_000 + i * 10_000_000
            rec.write(topic, model, data, t)
            expected.append((topic, t, seqs[topic], data, name(model)))
            seqs[topic] += 1
        assert rec.count == n
    assert rec.closed
    return expected


def as_tuples(path: Path, topics: list[str] | None = None) -> Expected:
    return [
        (m.topic, m.log_time_ns, m.sequence, m.data, m.schema_name)
        for m in iter_messages(path, topics)
    ]


def test_summary_counts_per_channel(tmp_path: Path) -> None:
    path = tmp_path / "runs" / "deep" / "a.mcap"  # parent dirs are created
    expected = record(path)
    s = summarize(path)
    assert s.complete and s.path == path
    assert s.message_count == 3000
    assert s.start_ns == expected[0][1] and s.end_ns == expected[-1][1]
    assert s.duration_s == pytest.approx(29.99)
    by_topic = {c.topic: c for c in s.channels}
    assert [c.topic for c in s.channels] == sorted(by_topic)
    for topic, model in TOPICS:
        c = by_topic[topic]
        assert c.count == sum(1 for e in expected if e[0] == topic) > 0
        assert c.schema_name == name(model)
        assert c.message_encoding == "json"


def test_round_trip_order_bytes_sequence(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    expected = record(path, chunk_size=16 * 1024)  # several chunks
    assert as_tuples(path) == expected


def test_topic_filter_and_read_json(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    expected = record(path)
    want = [TOPICS[0][0], TOPICS[2][0]]
    assert as_tuples(path, want) == [e for e in expected if e[0] in want]
    decoded = list(read_json(path, iter([TOPICS[1][0]])))
    assert decoded == [(e[0], e[1], json.loads(e[3])) for e in expected if e[0] == TOPICS[1][0]]
    assert Pressure(**decoded[0][2]).sensor == "bar30"


def test_schema_header_and_metadata_in_file(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    record(path, n=50, profile="eaauvs", metadata={"vehicle": "auv1", "mission": "m7"})
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        metadata = list(reader.iter_metadata())
    assert (header.profile, header.library) == ("eaauvs", "eaauvs")
    assert set(schemas) == {name(Pressure), name(Heading)}  # one schema per model
    for model in (Pressure, Heading):
        assert schemas[name(model)].encoding == "jsonschema"
        assert json.loads(schemas[name(model)].data) == model.model_json_schema()
    assert len(summary.channels) == len(TOPICS)  # one channel per topic
    assert [(m.name, m.metadata) for m in metadata] == [
        ("eaauvs.recording", {"mission": "m7", "vehicle": "auv1"})
    ]


def test_chunked_lz4(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    record(path, chunk_size=16 * 1024)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 1
    assert {c.compression for c in summary.chunk_indexes} == {"lz4"}


def test_identical_recordings_are_byte_identical(tmp_path: Path) -> None:
    a, b = tmp_path / "x" / "a.mcap", tmp_path / "y" / "b.mcap"
    record(a, metadata={"k": "v", "a": "b"})
    record(b, metadata={"a": "b", "k": "v"})  # metadata order does not matter
    assert a.read_bytes() == b.read_bytes()


def test_write_after_close_raises_and_close_idempotent(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "a.mcap")
    rec.write(TOPICS[0][0], Pressure, payload(Pressure, 1), 5)
    rec.write(TOPICS[2][0], Heading, payload(Heading, 1), 6)
    assert rec.close() == 2
    before = rec.path.read_bytes()
    assert rec.close() == 2
    for topic, model in (TOPICS[0], ("eaauvs/new/topic", Heading)):
        with pytest.raises(RecordingClosed, match="closed"):
            rec.write(topic, model, b"{}", 7)
    assert issubclass(RecordingClosed, RuntimeError)
    assert rec.count == 2 and rec.path.read_bytes() == before
    assert summarize(rec.path).message_count == 2


def test_topic_with_other_model_rejected(tmp_path: Path) -> None:
    with Recorder(tmp_path / "a.mcap") as rec:
        rec.write(TOPICS[0][0], Pressure, payload(Pressure, 1), 1)
        with pytest.raises(ValueError, match="Pressure"):
            rec.write(TOPICS[0][0], Heading, payload(Heading, 1), 2)
        assert rec.count == 1


def test_empty_recording(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    Recorder(path).close()
    s = summarize(path)
    assert (s.message_count, s.start_ns, s.end_ns, s.channels, s.complete) == (0, 0, 0, [], True)
    assert list(iter_messages(path)) == []


def test_garbage_missing_and_empty_files(tmp_path: Path) -> None:
    garbage = tmp_path / "x.mcap"
    garbage.write_bytes(b"this is not an mcap file at all" * 10)
    with pytest.raises(RecordingError, match=r"x\.mcap is not an MCAP file"):
        summarize(garbage)
    with pytest.raises(RecordingError, match="not an MCAP file"):
        iter_messages(garbage)  # raised eagerly, before iteration
    with pytest.raises(RecordingError, match=r"nope\.mcap does not exist"):
        summarize(tmp_path / "nope.mcap")
    (tmp_path / "e.mcap").write_bytes(b"")
    with pytest.raises(RecordingError, match=r"e\.mcap is empty"):
        summarize(tmp_path / "e.mcap")
    with pytest.raises(RecordingError, match="cannot be read"):
        summarize(tmp_path)  # a directory


def test_truncated_file_recovers_complete_chunks(tmp_path: Path) -> None:
    """Documented choice: a truncated file is scanned; complete chunks are recovered."""
    path = tmp_path / "a.mcap"
    expected = record(path, chunk_size=16 * 1024)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])

    s = summarize(cut)
    assert not s.complete
    assert 0 < s.message_count < len(expected)
    got = as_tuples(cut)
    assert got == expected[: len(got)] and len(got) == s.message_count
    assert s.start_ns == expected[0][1] and s.end_ns == got[-1][1]
    for c in s.channels:
        assert c.count == sum(1 for g in got if g[0] == c.topic)
        assert c.schema_name == name(dict(TOPICS)[c.topic])
    assert "not closed properly" in format_summary(s)
    assert [m[0] for m in read_json(cut, [TOPICS[2][0]])] == [
        g[0] for g in got if g[0] == TOPICS[2][0]
    ]

    # Cut inside the header: still MCAP magic, nothing recoverable.
    head = tmp_path / "head.mcap"
    head.write_bytes(path.read_bytes()[:12])
    s = summarize(head)
    assert (s.message_count, s.channels, s.complete) == (0, [], False)


def test_format_summary(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    expected = record(path, n=400)
    text = format_summary(summarize(path))
    lines = text.splitlines()
    assert lines[0] == f"file:      {path}"
    assert lines[1] == "duration:  3.990 s"
    assert lines[2] == "messages:  400"
    rows = [ln.split() for ln in lines if ln.startswith("eaauvs/")]
    assert [r[0] for r in rows] == sorted(t for t, _ in TOPICS)
    for topic, count, schema in rows:
        assert int(count) == sum(1 for e in expected if e[0] == topic)
        assert schema == name(dict(TOPICS)[topic])


def test_a_remote_message_under_overlapping_subscriptions_is_recorded_once(tmp_path: Path) -> None:
    """Zenoh hands a remote sample to every subscriber whose pattern matches; under ``rep/**``,
    ``rep/depth/**`` and ``rep/*/pressure`` (and ``rep/**`` again, for another owner) each subscription
    still gets it, and the recording holds it once, for a vehicle's identified samples and a plain
    client's unidentified ones alike."""
    import asyncio

    import zenoh

    from eaauvs._bus import Bus
    from eaauvs._clock import WallClock
    from eaauvs._messages import Counter
    from eaauvs._mission import NetworkSpec
    from eaauvs._network import open_session

    from conftest import endpoint

    root = "eaauvs/t/rep"
    sent = {f"{root}/depth/pressure": 5, f"{root}/nav/heading": 4, f"{root}/depth/sonar": 3}
    plain_key, plain_count = f"{root}/depth/pressure", 2  # from a session without a bus: no source named
    patterns = [f"{root}/**", f"{root}/depth/**", f"{root}/*/pressure", f"{root}/**"]
    path = tmp_path / "b.mcap"
    ep = endpoint()
    published: list[tuple[str, int]] = []

    async def main() -> str:
        a = open_session(NetworkSpec(listen=[ep]))
        b = open_session(NetworkSpec(listen=[], connect=[ep]))
        c = open_session(NetworkSpec(listen=[], connect=[ep]))
        recorder = Recorder(path)
        try:
            bus_a = Bus(a, WallClock(), event_key="eaauvs/t/event/bus", recorder=recorder)
            bus_b = Bus(b, WallClock(), event_key="eaauvs/t/event/bus")
            subs = [bus_a.subscribe(p, Counter, owner=f"sub{i}", maxlen=100) for i, p in enumerate(patterns)]
            for key in sent:
                assert await bus_b.wait_remote_subscriber(key, Counter, 10)
            loop = asyncio.get_running_loop()
            matched = asyncio.Event()
            pub_c = c.declare_publisher(plain_key)
            listener = pub_c.declare_matching_listener(
                lambda status: status.matching and loop.call_soon_threadsafe(matched.set))
            if not pub_c.matching_status.matching:
                await asyncio.wait_for(matched.wait(), 10)
            for key, count in sent.items():
                for _ in range(count):
                    n = len(published)
                    bus_b.publish(key, Counter(t=float(n), n=n))
                    published.append((key, n))
            for _ in range(plain_count):
                n = len(published)
                pub_c.put(Counter(t=float(n), n=n).model_dump_json())
                published.append((plain_key, n))
            bus_a.publish("eaauvs/t/own", Counter(t=0.0, n=len(published)))
            for pattern, sub in zip(patterns, subs):
                expected = [n for key, n in published if zenoh.KeyExpr(pattern).includes(key)]
                got = [(await asyncio.wait_for(sub.get(), 10))[1].n for _ in expected]
                assert sorted(got) == expected, pattern
            listener.undeclare()
            pub_c.undeclare()
            bus_a.close()
            bus_b.close()
            return str(b.zid())
        finally:
            recorder.close()
            c.close()
            b.close()
            a.close()

    zid = asyncio.run(main())
    summary = summarize(path)
    assert {(ch.topic, ch.origin): ch.count for ch in summary.channels} == {
        **{(key, f"remote:{zid}"): count for key, count in sent.items()},
        (plain_key, "remote:unidentified"): plain_count,
        ("eaauvs/t/own", ""): 1,
    }
    recorded = sorted(json.loads(m.data)["n"] for m in iter_messages(path) if m.topic.startswith(root))
    assert recorded == [n for _, n in published]
    assert summary.message_count == len(published) + 1
    assert f"messages:  {len(published) + 1}" in format_summary(summary).splitlines()
