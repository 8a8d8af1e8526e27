"""Security against anyone who reaches the vehicle's Zenoh port (real Zenoh sessions on loopback, real keys).

The attacks are those that once worked against ``missions/torpedo-survey.yaml``: puts on actuators,
setpoints, the safety state, events, representations, sensors, truth and the internal command keys; a
put on a wildcard key; an unsigned acknowledgement; an oversized payload. Each is refused and reported,
and the vehicle does exactly what it does without them: on the simulated clock, the recording of an
attacked run equals the recording of a clean one, message for message, but for the bus's reports.
"""

from __future__ import annotations

import asyncio
import json
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import zenoh

from eaauvs import Mission, Registry, Runtime, load_mission
from eaauvs.commands import Signer
from eaauvs._messages import Acknowledge, OperatorReply
from eaauvs._pki import load_signing_key
from eaauvs._recording import iter_messages, read_json

from conftest import MISSIONS, endpoint

pytestmark = [pytest.mark.mission, pytest.mark.usefixtures("warm_kernels")]  # wall-clock missions: a warm numba cache

ROOT = "eaauvs/auv1"


def raw_session(connect: list[str]) -> zenoh.Session:
    """A plain zenoh-python client, as an attacker would open one."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    return zenoh.open(cfg)


ACT = json.dumps({"t": 1.0, "value": 0.26, "unit": "rad", "source": "autopilot"})
ATTACKS: list[tuple[str, bytes | str]] = [
    (f"{ROOT}/actuator/rudder_rad", ACT),
    (f"{ROOT}/actuator/n_rpm", json.dumps({"t": 1.0, "value": 0.0, "unit": "rpm", "source": "autopilot"})),
    (f"{ROOT}/setpoint/heading", json.dumps({"t": 1.0, "value": 3.0})),
    ("eaauvs/**", ACT),
    (f"{ROOT}/**", ACT),
    (f"{ROOT}/event/danger", json.dumps({"t": 1.0, "kind": "danger.leak", "severity": "critical",
                                         "source": "diagnostic", "text": "leak", "data": {}})),
    (f"{ROOT}/safety/state", json.dumps({"t": 1.0, "level": "all_stop", "reasons": ["forged"]})),
    (f"{ROOT}/rep/depth/depth-from-pressure", json.dumps({"kind": "depth", "source": "depth-from-pressure",
                                                          "stamp": 1.0, "seq": 9999, "value": {"depth": 40.0},
                                                          "confidence": 1.0, "context": {"stamp": 1.0}})),
    (f"{ROOT}/sensor/pressure", json.dumps({"t": 1.0, "pressure": 500000.0})),
    (f"{ROOT}/truth", json.dumps({"t": 1.0, "eta": [0] * 6, "nu": [0] * 6})),
    (f"{ROOT}/control/depth-from-pressure", json.dumps({"t": 1.0, "agent": "depth-from-pressure",
                                                        "action": "inhibit", "reason": "forged"})),
    (f"{ROOT}/command/ack", json.dumps({"t": 1.0, "by": "pilot", "limits": []})),
    (f"{ROOT}/operator/ack", json.dumps({"t": 0.0, "by": "pilot", "limits": []})),  # unsigned, old style
    (f"{ROOT}/operator/ack", b"x" * (1024 * 1024)),  # 1 MiB
]


DENIED = {"actuator", "setpoint", "event", "safety", "rep", "sensor", "truth", "control", "command"}


class Attacker(threading.Thread):
    """Puts every attack in turn, as fast as it can, until stopped (bounded: it stops itself after 60 s)."""

    def __init__(self, connect: list[str]) -> None:
        super().__init__(daemon=True)
        self.connect = connect
        self.stop = threading.Event()
        self.ready = threading.Event()
        self.sent = 0
        self.unseen: set[str] = set()  # categories the vehicle had not refused when its clock started

    def run(self) -> None:
        session = raw_session(self.connect)
        try:
            # a put goes only where this session knows a subscriber: wait until it knows the vehicle's guard
            # of every category attacked (one subscriber each, declared one after the other)
            known = []
            for key, _ in ATTACKS:
                if "*" not in key and key.split("/")[2] in DENIED:
                    matched = threading.Event()
                    probe = session.declare_publisher(key)
                    probe.declare_matching_listener(lambda st, ev=matched: st.matching and ev.set())
                    if probe.matching_status.matching:
                        matched.set()
                    known.append((probe, matched))  # the publisher held, with its listener, until all match
            for _, matched in known:
                matched.wait(20)
            # one of each first, blocking until the transport takes it: the flood that follows is put with
            # Zenoh's default congestion control, which drops on a full queue, and the 1 MiB payloads keep the
            # queue full, so on a loaded machine a category might go unseen for seconds
            for key, payload in ATTACKS:
                session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                self.sent += 1
            self.ready.set()
            deadline = time.monotonic() + 60
            while not self.stop.is_set() and time.monotonic() < deadline:
                for key, payload in ATTACKS:
                    session.put(key, payload)
                    self.sent += 1
                time.sleep(0.001)
        finally:
            self.ready.set()
            session.close()


def run_recorded(mission: Mission, registry: Registry, record: Path, attacker: Attacker | None) -> Any:
    def started(rt: Runtime) -> None:
        if attacker is not None:
            attacker.start()
            attacker.ready.wait(10)
            # the simulated clock waits (this runs in the runtime's loop, before the first step) until the
            # vehicle has refused something on every category attacked: a slow machine cannot make the
            # attacked run end before the attack reached it
            # (no assert here: it would crash the agent in whose step this runs and change the recording)
            deadline = time.monotonic() + 60
            while not DENIED <= {c for (reason, c) in rt.bus.stats.rejected if reason == "denied"}:
                if time.monotonic() > deadline:
                    attacker.unseen = DENIED - {c for (reason, c) in rt.bus.stats.rejected if reason == "denied"}
                    break
                time.sleep(0.01)

    runtime = Runtime(mission, registry, record=record, on_started=started, handle_signals=False)
    try:
        return asyncio.run(runtime.run()), runtime
    finally:
        if attacker is not None:
            attacker.stop.set()
            attacker.join(10)


def test_attacks_from_a_remote_peer_change_nothing_and_are_reported(tmp_path, registry):
    base = load_mission(MISSIONS / "torpedo-survey.yaml", registry)
    ep = endpoint()
    # the first 240 s of the survey (its success criteria are for the whole of it)
    mission = base.model_copy(update={"network": base.network.model_copy(update={"listen": [ep]}),
                                      "clock": base.clock.model_copy(update={"until": 240.0}), "success": []})
    clean, _ = run_recorded(mission, registry, tmp_path / "clean.mcap", None)
    attacker = Attacker([ep])
    t0 = time.monotonic()
    attacked, runtime = run_recorded(mission, registry, tmp_path / "attacked.mcap", attacker)
    wall = time.monotonic() - t0
    assert not attacker.unseen, f"in 60 s the vehicle refused nothing on {sorted(attacker.unseen)}"
    assert attacker.sent > len(ATTACKS) * 20, attacker.sent
    assert clean.status == attacked.status == "succeeded", (clean.reasons, attacked.reasons)

    def stream(path: Path) -> list[tuple[int, str, bytes]]:
        """Every message but the bus's reports, in a canonical order: by instant, then by topic and payload. The
        reports arrive on the loop at wall-clock moments, which may reorder messages of one simulated instant
        (never their content or their instant); the final instant, where the run stops, is left out."""
        end = int(mission.clock.until * 1e9)
        return sorted((m.log_time_ns, m.topic, m.data) for m in iter_messages(path)
                      if m.topic != f"{ROOT}/event/bus" and m.log_time_ns < end)

    # everything the vehicle did, saw and decided is the same, message for message
    attacked_stream, clean_stream = stream(tmp_path / "attacked.mcap"), stream(tmp_path / "clean.mcap")
    first = next((i for i, (a, b) in enumerate(zip(attacked_stream, clean_stream)) if a != b),
                 min(len(attacked_stream), len(clean_stream)))
    if attacked_stream != clean_stream:  # not an assert: pytest's diff of two long lists outlasts the timeout
        pytest.fail(f"{len(attacked_stream)} messages attacked, {len(clean_stream)} clean; the first difference, "
                    f"at {first}: {attacked_stream[first:first + 2]!r} against {clean_stream[first:first + 2]!r}")
    # nothing from the attacker was recorded as delivered: no channel carries a remote origin
    assert not [m for m in iter_messages(tmp_path / "attacked.mcap") if m.origin]
    reports = [d for topic, _, d in read_json(tmp_path / "attacked.mcap") if topic == f"{ROOT}/event/bus"]
    denied = {d["data"]["category"] for d in reports if d["kind"] == "bus.remote_denied"}
    assert denied >= DENIED
    kinds = {d["kind"] for d in reports}
    assert {"bus.wildcard_key", "bus.malformed_payload", "bus.oversize_payload"} <= kinds, kinds
    # reported once a second per origin and category, not once per sample or per key
    per_category = {}
    for d in reports:
        if d["kind"] == "bus.remote_denied":
            per_category[d["data"]["category"]] = per_category.get(d["data"]["category"], 0) + 1
    assert max(per_category.values()) <= wall + 2, (per_category, wall)
    totals = runtime.bus.stats.rejected
    assert totals[("denied", "actuator")] >= 5  # the transport lets 10 a second per category through to be counted
    assert sum(d["data"]["count"] for d in reports if d["kind"] == "bus.remote_denied"
               and d["data"]["category"] == "actuator") == totals[("denied", "actuator")]


# -- signed commands against a live wall-clock mission --------------------------------------------------


class Operator:
    """A console's side of the command path: signs, puts on operator/<command>, reads operator/reply."""

    def __init__(self, connect: list[str], vehicle: str = "rov1") -> None:
        self.session = raw_session(connect)
        self.vehicle = vehicle
        self.replies: list[OperatorReply] = []
        self.got = threading.Condition()
        self.session.declare_subscriber(f"eaauvs/{vehicle}/operator/reply", self._on_reply)
        self.publisher = self.session.declare_publisher(f"eaauvs/{vehicle}/operator/ack")
        matched = threading.Event()
        self.publisher.declare_matching_listener(lambda st: st.matching and matched.set())
        if self.publisher.matching_status.matching:
            matched.set()
        assert matched.wait(10), "the interface agent never subscribed"

    def _on_reply(self, sample: zenoh.Sample) -> None:
        with self.got:
            self.replies.append(OperatorReply.model_validate_json(sample.payload.to_bytes()))
            self.got.notify_all()

    def send(self, payload: str, timeout: float = 10.0) -> OperatorReply:
        """Put one signed command and wait for its reply."""
        with self.got:
            n = len(self.replies)
            self.publisher.put(payload)
            assert self.got.wait_for(lambda: len(self.replies) > n, timeout), "no reply"
            return self.replies[n]

    def close(self) -> None:
        self.session.close()


class LiveMission:
    """A wall-clock mission in a thread, stopped on leaving."""

    def __init__(self, mission: Mission, registry: Registry) -> None:
        self.started = threading.Event()
        self.runtime = Runtime(mission, registry, realtime=True, handle_signals=False,
                               on_started=lambda rt: self.started.set())
        self.box: dict[str, Any] = {}
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        async def main() -> Any:
            self.box["loop"] = asyncio.get_running_loop()
            return await self.runtime.run()
        self.box["result"] = asyncio.run(main())

    def __enter__(self) -> "LiveMission":
        self.thread.start()
        assert self.started.wait(20)
        return self

    def sees(self, key: str, model: type) -> None:
        """Wait until the mission's bus knows a remote subscriber of ``key`` (Zenoh's matching status)."""
        future = asyncio.run_coroutine_threadsafe(self.runtime.bus.wait_remote_subscriber(key, model, 10),
                                                  self.box["loop"])
        assert future.result(15), f"the mission never saw a subscriber of {key}"

    def __exit__(self, *exc: object) -> None:
        if self.thread.is_alive():
            try:
                self.box["loop"].call_soon_threadsafe(self.runtime.request_stop, "the test is done", None)
            except RuntimeError:  # the mission has just ended by itself
                pass
        self.thread.join(20)


def commanded_mission(listen: str, keys: Path, record: Path) -> Mission:
    return Mission.model_validate({
        "name": "commanded", "vehicle": {"type": "idle", "name": "rov1"}, "clock": {"until": 120},
        "safety": {"max_depth": {"limit_m": 30.0}},
        "network": {"listen": [listen], "commanders": [
            {"name": "pilot", "role": "operator", "public_key": str(keys / "operator.sign.pub")},
            {"name": "deck", "role": "viewer", "public_key": str(keys / "viewer.sign.pub")}]},
        "record": str(record)})


def test_signed_commands_are_obeyed_and_replays_forgeries_and_viewers_refused(tmp_path, keys, registry):
    listen = endpoint()
    pilot = Signer("pilot", load_signing_key(keys / "operator.sign.key"))
    deck = Signer("deck", load_signing_key(keys / "viewer.sign.key"))
    ack = Acknowledge(t=0.0, by="anyone", limits=[])
    with LiveMission(commanded_mission(listen, keys, tmp_path / "one.mcap"), registry) as live:
        op = Operator([listen])
        live.sees("eaauvs/rov1/operator/reply", OperatorReply)
        try:
            good = pilot.sign("rov1", "ack", ack).model_dump_json()
            first = op.send(good)
            assert first.accepted and first.signer == "pilot", first
            answers = [op.send(good)]  # the same bytes again
            stale = Signer("pilot", pilot._key, wall_ns=lambda: time.time_ns() - 10 * 10**9)
            future = Signer("pilot", pilot._key, wall_ns=lambda: time.time_ns() + 10 * 10**9)
            for cmd in (deck.sign("rov1", "ack", ack), stale.sign("rov1", "ack", ack),
                        future.sign("rov1", "ack", ack),
                        Signer("mallory", pilot._key).sign("rov1", "ack", ack),
                        pilot.sign("rov1", "ack", ack).model_copy(update={"body": '{"t":0.0,"by":"x","limits":[]}'})):
                answers.append(op.send(cmd.model_dump_json()))
        finally:
            op.close()
    reasons = [a.reason for a in answers]
    assert [a.accepted for a in answers] == [False] * 6, reasons
    # a command 10 s old is both stale and older than this young mission: the verifier names the latter
    for reply, expected in zip(answers, ["replayed or older", "which may not send 'ack'", "before this mission started",
                                         "future-dated", "unknown signer 'mallory'", "bad signature"]):
        assert expected in reply.reason, (expected, reply.reason)
    events = [d for topic, _, d in read_json(tmp_path / "one.mcap") if topic.startswith("eaauvs/rov1/event/")]
    refused = [e for e in events if e["kind"] == "operator.command_refused"]
    assert [e["data"]["reason"] for e in refused] == reasons  # every refusal is an event with its reason
    acked = [e for e in events if e["kind"] == "safety.acknowledged"]
    assert len(acked) == 1 and acked[0]["data"]["by"] == "pilot"  # the authenticated signer, not the body's 'by'
    # the vehicle's own events are recorded as its own; the commands as what came from outside
    origins = {m.topic: m.origin for m in iter_messages(tmp_path / "one.mcap")}
    assert origins["eaauvs/rov1/operator/ack"].startswith("remote:")
    assert origins["eaauvs/rov1/event/safety"] == "" and origins["eaauvs/rov1/command/ack"] == ""

    # the first mission's accepted command, replayed into a later mission, is refused
    with LiveMission(commanded_mission(listen, keys, tmp_path / "two.mcap"), registry) as live:
        op = Operator([listen])
        live.sees("eaauvs/rov1/operator/reply", OperatorReply)
        try:
            replayed = op.send(good)
        finally:
            op.close()
    assert not replayed.accepted and "before this mission started" in replayed.reason, replayed


# -- floods ------------------------------------------------------------------------------------------


def run_realtime(record: Path, flood_rate: float | None) -> tuple[dict[str, Any], str]:
    """torpedo-survey on the wall clock for 10 s as a real process; with ``flood_rate``, a second process
    floods it at that many messages a second for 5 s, from 1 s after the start. The summary and the
    flooder's last line."""
    import subprocess
    import sys

    from conftest import REPO

    ep = endpoint()
    proc = subprocess.Popen([sys.executable, "-m", "eaauvs", "run", "missions/torpedo-survey.yaml", "--realtime",
                             "--until", "10", "--listen", ep, "--record", str(record), "--json", "--no-progress"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    flooder = None
    try:
        assert "started" in proc.stderr.readline()
        if flood_rate is not None:
            flooder = subprocess.Popen([sys.executable, str(REPO / "tests" / "flood_peer.py"), ep, "auv1",
                                        str(flood_rate), "5"], stdout=subprocess.PIPE, text=True)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode in (0, 1), err
        said = flooder.communicate(timeout=30)[0] if flooder is not None else ""
        return json.loads(out), said
    finally:
        for p in (proc, flooder):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()


@pytest.mark.xdist_group("wall_clock")
def test_a_flood_of_ten_thousand_messages_a_second_does_not_reach_the_loops(tmp_path):
    clean, _ = run_realtime(tmp_path / "clean.mcap", None)
    flooded, said = run_realtime(tmp_path / "flooded.mcap", 10_000)
    assert said.startswith("flooding"), said
    sent = int(said.split("sent ")[1].split()[0])
    assert sent >= 45_000, said  # 10,000 a second for 5 s, give or take the flooder's own pace
    # (what the flood costs the fast loop in deadline misses and in the plant's rate is a wall-clock figure:
    # bench/bench_security.py measures it; here, that none of it got in)
    # of what the flood sent, only operator commands were delivered (to the verifier, which refused them), and
    # the torpedo published the same keys as without the flood, but for its reports and replies about it
    assert {m.topic for m in iter_messages(tmp_path / "flooded.mcap") if m.origin} == {f"{ROOT}/operator/ack"}

    def own_keys(path: Path) -> set[str]:
        return {m.topic for m in iter_messages(path) if not m.topic.startswith((f"{ROOT}/event/", f"{ROOT}/operator/"))}
    assert own_keys(tmp_path / "flooded.mcap") == own_keys(tmp_path / "clean.mcap")
    # what was refused was said: denied keys, wildcards, malformed and rate-limited commands
    events = [d for topic, _, d in read_json(tmp_path / "flooded.mcap") if "/event/" in topic]
    kinds = {d["kind"] for d in events}
    assert {"bus.remote_denied", "bus.wildcard_key", "bus.rate_limited", "bus.malformed_payload"} <= kinds, kinds
    assert "danger.leak" not in kinds and flooded["status"] == clean["status"]
    refused = [d for d in events if d["kind"] == "operator.command_refused"]
    # at most the rate limit's worth of bad signatures reached the verifier: 100 at once, then 50 a second
    assert 0 < len(refused) <= 100 + 50 * 6, len(refused)
    assert all(d["data"]["reason"].startswith(("unknown signer", "bad signature")) for d in refused)
