"""The README's key table is the one the code generates, and it lists every key the missions publish."""

from __future__ import annotations

import asyncio
import json
import threading

import pytest
import zenoh

from eaauvs import Event, Mission, Registry, Runtime
from eaauvs import _key_table as key_table
from eaauvs.commands import COMMAND_MODELS
from eaauvs._keys import CATEGORIES
from eaauvs._recording import iter_messages, summarize
from eaauvs._sensor_messages import SENSOR_MESSAGES

from conftest import REPO, endpoint, run_cli

README = REPO / "README.md"


def test_the_readme_table_is_the_generated_one(registry: Registry):
    text = README.read_text()
    assert text.count(key_table.BEGIN) == 1 and text.count(key_table.END) == 1
    assert key_table.replace(text, key_table.markdown(registry)) == text, \
        "regenerate with: eaauvs key-table --write README.md"


def test_the_cli_prints_the_table(registry: Registry):
    proc = run_cli("key-table")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == key_table.markdown(registry)


def test_every_sensor_payload_has_its_fields_and_units(registry: Registry):
    published = {model for model, _ in key_table._sensor_models(registry).values()}
    assert published <= set(SENSOR_MESSAGES)
    assert set(key_table.SENSOR_UNITS) == set(SENSOR_MESSAGES)
    for model, units in key_table.SENSOR_UNITS.items():
        assert list(units) == list(model.model_fields), model.__name__
        assert all(units.values()), model.__name__


def test_patterns_are_in_the_key_module_and_commands_are_known(registry: Registry):
    keys = key_table.all_keys(registry)
    assert {k.category for k in keys} <= CATEGORIES
    assert len({k.pattern for k in keys}) == len(keys)
    assert set(key_table.COMMAND_SUBSCRIBERS) <= set(COMMAND_MODELS)


@pytest.mark.mission
@pytest.mark.parametrize("name", ["default", "torpedo-survey", "hull-inspection", "openrov-station-keeping"])
def test_every_recorded_key_is_in_the_table_with_its_payload(name, shipped_run, registry: Registry):
    _, record = shipped_run(name)
    keys = key_table.all_keys(registry)
    channels = summarize(record).channels
    assert channels
    unlisted, wrong = [], []
    for c in channels:
        root, vehicle, relative = c.topic.split("/", 2)
        assert root == "eaauvs", c.topic
        key = key_table.match(keys, relative)
        if key is None:
            unlisted.append(c.topic)
        elif c.schema_name not in {f"{m.__module__}.{m.__qualname__}" for m in key.models}:
            wrong.append((c.topic, c.schema_name, key.pattern))
    assert not unlisted and not wrong, (unlisted, wrong)
    # an event goes on event/<the first part of its kind>
    events = [c.topic for c in channels if c.topic.split("/")[2] == "event"]
    for m in iter_messages(record, events):
        kind = json.loads(m.data)["kind"]
        assert m.topic.rsplit("/", 1)[1] == kind.split(".", 1)[0], (m.topic, kind)


def _raw_session(connect: list[str]) -> zenoh.Session:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    return zenoh.open(cfg)


@pytest.mark.mission
def test_the_bus_reports_a_malformed_payload_on_event_bus(registry: Registry):
    ep = endpoint()
    mission = Mission.model_validate({
        "name": "t", "vehicle": {"type": "idle"}, "clock": {"mode": "realtime", "until": 60},
        "network": {"listen": [ep], "accept_remote": ["sensor/**"]},
        "agents": [{"type": "depth-from-pressure", "name": "depth"}]})
    started, reported, matched = threading.Event(), threading.Event(), threading.Event()
    runtime = Runtime(mission, registry, on_started=lambda rt: started.set(), handle_signals=False)
    keys: list[str] = []

    def on_event(sample: zenoh.Sample) -> None:
        if json.loads(sample.payload.to_bytes())["kind"] == "bus.malformed_payload":
            keys.append(str(sample.key_expr))
            reported.set()

    async def main() -> None:
        loop = asyncio.get_running_loop()
        task = asyncio.create_task(runtime.run())
        try:
            assert await loop.run_in_executor(None, started.wait, 10)
            raw = _raw_session([ep])
            try:
                sub = raw.declare_subscriber("eaauvs/auv1/event/**", on_event)
                pub = raw.declare_publisher("eaauvs/auv1/sensor/pressure")
                listener = pub.declare_matching_listener(lambda st: st.matching and matched.set())
                if pub.matching_status.matching:
                    matched.set()
                assert await loop.run_in_executor(None, matched.wait, 10)
                for category in ("bus", "runtime"):  # wherever the report goes, the bus knows that we listen
                    assert await runtime.bus.wait_remote_subscriber(f"eaauvs/auv1/event/{category}", Event, 10)
                pub.put(b"{not json")
                assert await loop.run_in_executor(None, reported.wait, 10)
                for thing in (listener, sub, pub):
                    thing.undeclare()
            finally:
                raw.close()
        finally:
            runtime.request_stop(status=None)
            await task

    asyncio.run(main())
    assert keys == ["eaauvs/auv1/event/bus"]
