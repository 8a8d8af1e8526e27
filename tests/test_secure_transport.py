"""The secure deployment end to end: mutual TLS, access control by role, signed commands, a router between.

Real Zenoh sessions on loopback with explicit endpoints and no scouting, keys made by ``eaauvs keys init``
(``eaauvs._pki.init_keys``), missions loaded from YAML and run by a real runtime on the wall clock in a
thread. Every wait is on an event (matching status, a reply, a sample); a "nothing arrives" is given
``ABSENCE_S`` only after a positive control has shown that the same path delivers.
"""

from __future__ import annotations

import asyncio
import datetime as dt
import json
import threading
from pathlib import Path
from typing import Any

import pytest
import zenoh

from eaauvs import Mission, Registry, Runtime, load_mission
from eaauvs._ack import operator_network
from eaauvs.commands import Signer
from eaauvs._errors import NetworkError
from eaauvs._messages import Acknowledge, OperatorReply, SignedCommand
from eaauvs._mission import AccessSpec, NetworkSpec, TlsSpec
from eaauvs._network import access_control_config, open_session, zenoh_config
from eaauvs._pki import certificate_expiry, init_keys, load_signing_key
from eaauvs._recording import iter_messages, read_json

from conftest import free_port, run_cli

VEHICLE = "rov1"
ROOT = f"eaauvs/{VEHICLE}"
WAIT_S = 10.0  # upper bound on waiting for something that must happen
ABSENCE_S = 1.5  # how long something that must not happen is given to happen, after a positive control
ACK = Acknowledge(t=0.0, by="anyone", limits=[])


# -- helpers -------------------------------------------------------------------------------------------


def q(value: object) -> str:
    """A YAML scalar for a path or string (a JSON string is a YAML double-quoted scalar)."""
    return json.dumps(str(value))


def mission_text(keys: Path | None, *, listen: list[str], connect: tuple[str, ...] | list[str] = (), mode: str = "peer",
                 until: float = 120, record: Path | None = None, insecure: bool = False,
                 tls: dict[str, Path] | None = None, commanders: list[tuple[str, str, Path]] | None = None) -> str:
    """A mission file for the idle vehicle ``rov1``, block style (one field a line). With ``keys``, TLS with
    the vehicle's certificate (``tls`` replaces some of its files) and two commanders: ``operator`` (role
    operator, operator.sign.pub) and ``viewer`` (role viewer, viewer.sign.pub)."""
    lines = ["name: secure-transport", f"vehicle: {{type: idle, name: {VEHICLE}}}", "clock:", f"  until: {until:g}",
             "network:", f"  mode: {mode}", f"  listen: [{', '.join(listen)}]", f"  connect: [{', '.join(connect)}]"]
    if insecure:
        lines.append("  insecure: true")
    if keys is not None:
        files = {"ca": keys / "ca.pem", "certificate": keys / "vehicle.pem", "key": keys / "vehicle.key", **(tls or {})}
        lines.append("  tls:")
        lines += [f"    {field}: {q(path)}" for field, path in files.items()]
        if commanders is None:
            commanders = [("operator", "operator", keys / "operator.sign.pub"),
                          ("viewer", "viewer", keys / "viewer.sign.pub")]
    if commanders:
        lines.append("  commanders:")
        lines += [f"    - {{name: {name}, role: {role}, public_key: {q(pub)}}}" for name, role, pub in commanders]
    if record is not None:
        lines.append(f"record: {q(record)}")
    return "\n".join(lines) + "\n"


def load(path: Path, text: str, registry: Registry) -> Mission:
    path.write_text(text)
    return load_mission(path, registry)  # every check a mission file gets (files, key pair, issuer, expiry)


def tls_endpoint() -> str:
    return f"tls/127.0.0.1:{free_port()}"


def signer(keys: Path, role: str, name: str | None = None) -> Signer:
    return Signer(name or role, load_signing_key(keys / f"{role}.sign.key"))


class LiveVehicle:
    """A mission on the wall clock in a thread (as ``eaauvs run --realtime``), stopped on leaving.

    ``session``: a Zenoh session for the runtime to use instead of opening its own (it is not closed here).
    """

    def __init__(self, mission: Mission, registry: Registry, session: zenoh.Session | None = None) -> None:
        self.started = threading.Event()
        self.runtime = Runtime(mission, registry, realtime=True, handle_signals=False, session=session,
                               on_started=lambda rt: self.started.set())
        self.box: dict[str, Any] = {}
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        async def main() -> Any:
            self.box["loop"] = asyncio.get_running_loop()
            return await self.runtime.run()
        try:
            self.box["result"] = asyncio.run(main())
        except BaseException as exc:  # said by __enter__/result, not lost in the thread
            self.box["error"] = exc
            self.started.set()

    def __enter__(self) -> "LiveVehicle":
        self.thread.start()
        assert self.started.wait(20), "the mission never started"
        assert "error" not in self.box, self.box["error"]
        return self

    @property
    def session(self) -> zenoh.Session:
        assert self.runtime.session is not None
        return self.runtime.session

    def sees(self, key: str, model: type) -> None:
        """Wait until the mission's bus knows a remote subscriber of ``key`` (Zenoh's matching status)."""
        future = asyncio.run_coroutine_threadsafe(self.runtime.bus.wait_remote_subscriber(key, model, WAIT_S),
                                                  self.box["loop"])
        assert future.result(WAIT_S + 5), f"the mission never saw a subscriber of {key}"

    def __exit__(self, *exc: object) -> None:
        loop = self.box.get("loop")
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self.runtime.request_stop, "the test is done", None)
        self.thread.join(20)
        assert not self.thread.is_alive(), "the mission did not stop"

    @property
    def status(self) -> str:
        assert "error" not in self.box, self.box["error"]
        return self.box["result"].status


class Inbox:
    """Samples a subscriber received, with an event for the first (and optionally a shared one)."""

    def __init__(self, shared: threading.Event | None = None) -> None:
        self.keys: list[str] = []
        self.arrived = threading.Event()
        self.shared = shared

    def __call__(self, sample: zenoh.Sample) -> None:
        self.keys.append(str(sample.key_expr))
        self.arrived.set()
        if self.shared is not None:
            self.shared.set()


class Console:
    """An operator's (or viewer's) computer: one session, a publisher on ``operator/ack`` that knows when the
    vehicle's interface agent subscribes, and the replies from ``operator/reply``."""

    def __init__(self, spec: NetworkSpec) -> None:
        self.session = open_session(spec)
        self.replies: list[OperatorReply] = []
        self.got = threading.Condition()
        self.keep: list[Any] = [self.session.declare_subscriber(f"{ROOT}/operator/reply", self._on_reply)]
        self.publisher = self.session.declare_publisher(f"{ROOT}/operator/ack",
                                                        congestion_control=zenoh.CongestionControl.BLOCK)
        self.matched = threading.Event()
        self.keep.append(self.publisher.declare_matching_listener(lambda st: st.matching and self.matched.set()))
        if self.publisher.matching_status.matching:
            self.matched.set()

    def _on_reply(self, sample: zenoh.Sample) -> None:
        with self.got:
            self.replies.append(OperatorReply.model_validate_json(sample.payload.to_bytes()))
            self.got.notify_all()

    def subscribe(self, key: str, inbox: Inbox) -> Inbox:
        self.keep.append(self.session.declare_subscriber(key, inbox))
        return inbox

    def send(self, cmd: SignedCommand, timeout: float = WAIT_S) -> OperatorReply | None:
        """Put one signed command; its reply, or None if none came within ``timeout``."""
        with self.got:
            n = len(self.replies)
            self.publisher.put(cmd.model_dump_json())
            if not self.got.wait_for(lambda: len(self.replies) > n, timeout):
                return None
            return self.replies[n]

    @property
    def zid(self) -> str:
        return str(self.session.info.zid())

    def close(self) -> None:
        self.session.close()


def joined(console: Console, live: LiveVehicle) -> None:
    """The console is in: the vehicle's command subscriber reached it, and the vehicle knows its reply subscriber."""
    assert console.matched.wait(WAIT_S), "the interface agent's subscription never reached the console"
    live.sees(f"{ROOT}/operator/reply", OperatorReply)


def recorded_events(record: Path) -> list[dict[str, Any]]:
    return [d for topic, _, d in read_json(record) if topic.startswith(f"{ROOT}/event/")]


def command_events(record: Path) -> list[dict[str, Any]]:
    return [e for e in recorded_events(record) if e["kind"].startswith("operator.command_")]


def remote_samples(record: Path, topic: str) -> list[str]:
    """The origins of the remote samples recorded on ``topic`` (``remote:<zid>``, or ``remote:unidentified``
    when the sender attached no source info, as a plain ``put`` does not)."""
    return [m.origin for m in iter_messages(record) if m.topic == topic and m.origin]


# -- 1. an operator over mutual TLS ---------------------------------------------------------------------


def test_an_operator_over_mutual_tls_has_its_signed_ack_accepted_and_is_seen_as_operator(tmp_path, keys, registry):
    listen = tls_endpoint()
    record = tmp_path / "run.mcap"
    mission = load(tmp_path / "mission.yaml", mission_text(keys, listen=[listen], record=record), registry)
    assert mission.network.tls is not None and mission.network.tls.mutual  # mutual by default
    with LiveVehicle(mission, registry) as live:
        console = Console(operator_network([listen], keys, "operator"))
        try:
            joined(console, live)
            cmd = signer(keys, "operator").sign(VEHICLE, "ack", ACK)  # signed after the mission started
            reply = console.send(cmd)
            links = [(link.auth_identifier, str(link.src), str(link.dst)) for link in live.session.info.links()]
            transports = [str(t.zid) for t in live.session.info.transports()]
            operator_zid = console.zid
        finally:
            console.close()
    assert live.status == "succeeded"
    assert reply is not None, "no reply"
    assert (reply.command, reply.signer, reply.seq, reply.accepted, reply.reason) == ("ack", "operator", cmd.seq,
                                                                                        True, "")
    # the vehicle's side of the link authenticated the operator by its certificate's common name, over TLS
    assert [who for who, _, _ in links] == ["operator"], links
    assert all(end.startswith("tls/127.0.0.1:") for _, src, dst in links for end in (src, dst)), links
    assert transports == [operator_zid]
    # the interface agent accepted it and handed it on, with the authenticated signer as 'by'
    events = command_events(record)
    assert [(e["kind"], e["data"]["signer"], e["data"]["role"]) for e in events] == [
        ("operator.command_accepted", "operator", "operator")]
    handed = [d for topic, _, d in read_json(record) if topic == f"{ROOT}/command/ack"]
    assert [d["by"] for d in handed] == ["operator"]
    assert [o.startswith("remote:") for o in remote_samples(record, f"{ROOT}/operator/ack")] == [True]


# -- 2. a viewer ----------------------------------------------------------------------------------------


def test_a_viewer_receives_the_vehicles_publications_but_its_commands_never_reach_the_interface_agent(
        tmp_path, keys, registry):
    listen = tls_endpoint()
    record = tmp_path / "run.mcap"
    mission = load(tmp_path / "mission.yaml", mission_text(keys, listen=[listen], record=record), registry)
    stolen = signer(keys, "operator")  # the viewer holds the operator's signing key: its link still says viewer
    with LiveVehicle(mission, registry) as live:
        viewer = Console(operator_network([listen], keys, "viewer"))
        operator = None
        try:
            health = viewer.subscribe(f"{ROOT}/health/**", Inbox())
            assert health.arrived.wait(WAIT_S), "the viewer never received the vehicle's health"  # it is in
            live.sees(f"{ROOT}/operator/reply", OperatorReply)  # a reply would reach the viewer
            assert [link.auth_identifier for link in live.session.info.links()] == ["viewer"]

            cmd = stolen.sign(VEHICLE, "ack", ACK)
            viewer.publisher.put(cmd.model_dump_json())
            viewer.session.put(f"{ROOT}/operator/ack", cmd.model_dump_json())  # and without a declared publisher
            with viewer.got:
                assert not viewer.got.wait_for(lambda: viewer.replies, ABSENCE_S), viewer.replies
            # the vehicle does not even tell a viewer that it subscribes to commands
            assert not viewer.matched.is_set() and not viewer.publisher.matching_status.matching

            # the control, in the same mission: the operator's command is heard, and its reply reaches the viewer
            operator = Console(operator_network([listen], keys, "operator"))
            joined(operator, live)
            accepted = operator.send(stolen.sign(VEHICLE, "ack", ACK))
            with viewer.got:
                assert viewer.got.wait_for(lambda: viewer.replies, WAIT_S), "the viewer never saw a reply"
        finally:
            viewer.close()
            if operator is not None:
                operator.close()
    assert live.status == "succeeded"
    assert accepted is not None and accepted.accepted, accepted
    assert [r.seq for r in viewer.replies] == [accepted.seq]
    # the interface agent heard one command, the operator's: nothing from the viewer reached it
    events = command_events(record)
    assert [(e["kind"], e["data"]["seq"]) for e in events] == [("operator.command_accepted", accepted.seq)], events
    assert [o.startswith("remote:") for o in remote_samples(record, f"{ROOT}/operator/ack")] == [True]
    assert len([d for topic, _, d in read_json(record) if topic == f"{ROOT}/command/ack"]) == 1


def test_a_command_signed_with_the_viewers_key_is_refused_for_its_role_even_through_the_operators_link(
        tmp_path, keys, registry):
    listen = tls_endpoint()
    record = tmp_path / "run.mcap"
    mission = load(tmp_path / "mission.yaml", mission_text(keys, listen=[listen], record=record), registry)
    with LiveVehicle(mission, registry) as live:
        operator = Console(operator_network([listen], keys, "operator"))
        try:
            joined(operator, live)
            cmd = signer(keys, "viewer").sign(VEHICLE, "ack", ACK)
            refused = operator.send(cmd)
        finally:
            operator.close()
    assert live.status == "succeeded"
    assert refused is not None, "no reply"
    assert (refused.signer, refused.seq, refused.accepted) == ("viewer", cmd.seq, False), refused
    assert refused.reason == "'viewer' has the role 'viewer', which may not send 'ack'", refused.reason
    events = command_events(record)
    assert [(e["kind"], e["severity"], e["data"]["signer"], e["data"]["reason"]) for e in events] == [
        ("operator.command_refused", "warning", "viewer", refused.reason)], events
    assert not [d for topic, _, d in read_json(record) if topic == f"{ROOT}/command/ack"]  # nothing handed on


def test_a_viewers_put_is_dropped_at_the_vehicles_ingress_even_once_it_knows_the_command_subscriber(
        tmp_path, keys, registry):
    """The second wall. The mission's rules never announce the command subscriber to a viewer, so a viewer's
    put is not even sent (above). Here the vehicle's session announces it to viewers too (a Zenoh that routed
    differently, or a client that sent blind, would be in the same place): the viewer's publisher matches, and
    the vehicle's ingress rule still drops its put, which the operator's, on the same rules, passes."""
    listen = tls_endpoint()
    record = tmp_path / "run.mcap"
    mission = load(tmp_path / "mission.yaml", mission_text(keys, listen=[listen], record=record), registry)
    rules = access_control_config(AccessSpec())
    viewer_policy = next(p for p in rules["policies"] if "viewer-cert_common_names" in p["subjects"])
    viewer_policy["rules"].append("announce")
    config = zenoh_config(mission.network)
    config.insert_json5("access_control", json.dumps(rules))
    session = zenoh.open(config)
    stolen = signer(keys, "operator")
    try:
        with LiveVehicle(mission, registry, session=session) as live:
            viewer = Console(operator_network([listen], keys, "viewer"))
            operator = Console(operator_network([listen], keys, "operator"))
            try:
                joined(viewer, live)  # the viewer now knows the interface agent's subscriber
                joined(operator, live)
                assert viewer.send(stolen.sign(VEHICLE, "ack", ACK), timeout=ABSENCE_S) is None
                accepted = operator.send(stolen.sign(VEHICLE, "ack", ACK))
                assert accepted is not None and accepted.accepted, accepted
                with viewer.got:  # the operator's reply reaches the viewer: its own would have
                    assert viewer.got.wait_for(lambda: viewer.replies, WAIT_S)
            finally:
                viewer.close()
                operator.close()
    finally:
        session.close()
    assert [r.seq for r in viewer.replies] == [accepted.seq]
    assert [e["kind"] for e in command_events(record)] == ["operator.command_accepted"]
    assert [o.startswith("remote:") for o in remote_samples(record, f"{ROOT}/operator/ack")] == [True]


# -- 3. outsiders ---------------------------------------------------------------------------------------


def bare_tls_peer(connect: str, trust: Path) -> zenoh.Session:
    """A TLS peer that trusts the vehicle's authority but has no certificate of its own."""
    config = zenoh.Config()
    for key, value in {"mode": "peer", "scouting/multicast/enabled": False, "scouting/delay": 0,
                       "listen/endpoints": [], "connect/endpoints": [connect],
                       "transport/link/tls/root_ca_certificate": str(trust)}.items():
        config.insert_json5(key, json.dumps(value))
    return zenoh.open(config)


def test_peers_without_a_certificate_or_with_one_from_another_ca_cannot_join(tmp_path, keys, registry):
    other = tmp_path / "other"
    init_keys(other)  # another authority, with certificates named vehicle, operator and viewer
    listen = tls_endpoint()
    record = tmp_path / "run.mcap"
    mission = load(tmp_path / "mission.yaml", mission_text(keys, listen=[listen], record=record), registry)
    stolen = signer(keys, "operator")  # they even hold the operator's signing key
    sessions: dict[str, zenoh.Session] = {}
    keep: list[Any] = []
    leaked = threading.Event()
    with LiveVehicle(mission, registry) as live:
        operator = None
        try:
            # the outsiders connect first, so they have had every chance by the time the operator is through
            sessions["no certificate"] = bare_tls_peer(listen, keys / "ca.pem")
            sessions["another CA's operator certificate"] = open_session(NetworkSpec(
                listen=[], connect=[listen], tls=TlsSpec(ca=keys / "ca.pem", certificate=other / "operator.pem",
                                                         key=other / "operator.key")))
            sessions["another CA's keys throughout"] = open_session(  # as a peer: silent when refused
                operator_network([listen], other, "operator").model_copy(update={"mode": "peer"}))
            sessions["plain TCP to the TLS port"] = open_session(NetworkSpec(listen=[], connect=[
                listen.replace("tls/", "tcp/", 1)]))
            inboxes = {name: Inbox(leaked) for name in sessions}
            for name, session in sessions.items():
                keep.append(session.declare_subscriber("eaauvs/**", inboxes[name],
                                                       allowed_origin=zenoh.Locality.REMOTE))

            operator = Console(operator_network([listen], keys, "operator"))  # the positive control
            health = operator.subscribe(f"{ROOT}/health/**", Inbox())
            joined(operator, live)
            assert health.arrived.wait(WAIT_S), "the operator never received the vehicle's health"

            for session in sessions.values():
                session.put(f"{ROOT}/operator/ack", stolen.sign(VEHICLE, "ack", ACK).model_dump_json())
            assert not leaked.wait(ABSENCE_S), {name: inbox.keys for name, inbox in inboxes.items() if inbox.keys}
            for name, session in sessions.items():
                assert session.info.peers_zid() == [] and session.info.routers_zid() == [], name
            assert [link.auth_identifier for link in live.session.info.links()] == ["operator"]
            assert [str(t.zid) for t in live.session.info.transports()] == [operator.zid]
            # in client mode a rejected certificate is an error at once, as a sentence
            with pytest.raises(NetworkError, match="cannot open the Zenoh session"):
                open_session(NetworkSpec(mode="client", listen=[], connect=[listen], tls=TlsSpec(
                    ca=keys / "ca.pem", certificate=other / "operator.pem", key=other / "operator.key")))
        finally:
            for session in sessions.values():
                session.close()
            if operator is not None:
                operator.close()
    assert live.status == "succeeded"
    assert command_events(record) == []
    assert not [m for m in iter_messages(record) if m.origin]  # nothing from outside reached the vehicle's bus


# -- 4. through a router --------------------------------------------------------------------------------


def test_a_signed_command_crosses_a_tls_router_holding_the_vehicle_certificate(tmp_path, keys, registry):
    """The vehicle and the operator each reach only the router. The vehicle connects in client mode: with
    Zenoh 1.10, two peers that cannot reach each other directly exchange nothing through a router."""
    at_router = tls_endpoint()
    router = open_session(NetworkSpec(mode="router", listen=[at_router], tls=TlsSpec(
        ca=keys / "ca.pem", certificate=keys / "vehicle.pem", key=keys / "vehicle.key")))
    record = tmp_path / "run.mcap"
    try:
        mission = load(tmp_path / "mission.yaml", mission_text(keys, listen=[], connect=[at_router], mode="client",
                                                                record=record), registry)
        with LiveVehicle(mission, registry) as live:
            console = Console(operator_network([at_router], keys, "operator"))
            try:
                joined(console, live)
                cmd = signer(keys, "operator").sign(VEHICLE, "ack", ACK)
                reply = console.send(cmd)
                router_zid = str(router.info.zid())
                hops = {"operator routers": [str(z) for z in console.session.info.routers_zid()],
                        "operator peers": [str(z) for z in console.session.info.peers_zid()],
                        "vehicle routers": [str(z) for z in live.session.info.routers_zid()],
                        "vehicle peers": [str(z) for z in live.session.info.peers_zid()]}
                at_router_links = sorted(link.auth_identifier for link in router.info.links())
            finally:
                console.close()
    finally:
        router.close()
    assert live.status == "succeeded"
    assert reply is not None, "no reply through the router"
    assert reply.accepted and reply.signer == "operator" and reply.seq == cmd.seq, reply
    assert hops == {"operator routers": [router_zid], "operator peers": [],
                    "vehicle routers": [router_zid], "vehicle peers": []}, hops
    assert at_router_links == ["operator", "vehicle"]  # the router authenticated both by certificate
    # the interface agent took it, once, and the recording marks it as from outside
    assert [e["kind"] for e in command_events(record)] == ["operator.command_accepted"]
    assert [o.startswith("remote:") for o in remote_samples(record, f"{ROOT}/operator/ack")] == [True]


# -- 5. refused at load, as sentences -------------------------------------------------------------------


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_validate_and_run_refuse_broken_tls_files_and_exposed_listeners_naming_file_and_line(tmp_path, keys):
    short = tmp_path / "short"
    init_keys(short, days=1)
    garbage = tmp_path / "garbage.pem"
    garbage.write_text("these are not the keys you are looking for\n")
    damaged = tmp_path / "damaged.pem"
    damaged.write_text("-----BEGIN CERTIFICATE-----\nZm9vYmFy\n-----END CERTIFICATE-----\n")
    tls = [tls_endpoint()]
    port = free_port()
    pilot = [("operator", "operator", keys / "operator.sign.pub")]
    # name: (mission text, the field's line marker, the field, what the sentence says)
    cases: dict[str, tuple[str, str, str, list[str]]] = {
        "missing-certificate": (
            mission_text(keys, listen=tls, tls={"certificate": tmp_path / "absent.pem"}), "    certificate:",
            "network.tls.certificate", [f"{tmp_path / 'absent.pem'} does not exist"]),
        "key-of-another-certificate": (
            mission_text(keys, listen=tls, tls={"key": keys / "operator.key"}), "    key:", "network.tls.key",
            [f"{keys / 'operator.key'} is not the private key of the certificate {keys / 'vehicle.pem'}"]),
        "garbage-certificate": (
            mission_text(keys, listen=tls, tls={"certificate": garbage}), "    certificate:",
            "network.tls.certificate", [f"{garbage} is not a PEM file"]),
        "damaged-certificate": (
            mission_text(keys, listen=tls, tls={"certificate": damaged}), "    certificate:",
            "network.tls.certificate", [f"{damaged} has a CERTIFICATE block that is damaged"]),
        "open-tcp": (
            mission_text(None, listen=[f"tcp/0.0.0.0:{port}"]), "  listen:", "network.listen",
            [f"listening on tcp/0.0.0.0:{port} reaches beyond loopback without TLS and authentication",
             "eaauvs keys init", "network.insecure: true"]),
        "expires-before-until": (
            mission_text(short, listen=tls, until=200000), "    certificate:", "network.tls.certificate",
            [f"{short / 'vehicle.pem'} expires on", "before the mission's end (200000 s from now)",
             "eaauvs keys init"]),
        "commander-key-is-a-certificate": (
            mission_text(keys, listen=tls, commanders=[("operator", "operator", keys / "operator.pem")]),
            "    - {name: operator", "network.commanders[0].public_key",
            [f"{keys / 'operator.pem'} holds a certificate, not an Ed25519 public key"]),
        "commander-key-is-a-tls-key": (
            mission_text(keys, listen=tls, commanders=[("operator", "operator", keys / "operator.key")]),
            "    - {name: operator", "network.commanders[0].public_key",
            [f"{keys / 'operator.key'} holds an ECDSA P-256 private key, not an Ed25519 public key"]),
    }
    paths = {}
    for name, (text, *_) in cases.items():
        paths[name] = tmp_path / f"{name}.yaml"
        paths[name].write_text(text)
    proc = run_cli("validate", *map(str, paths.values()))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == "", proc.stdout + proc.stderr
    assert f"eaauvs: {len(cases)} of {len(cases)} mission files are invalid" in proc.stderr
    lines = proc.stderr.splitlines()
    for name, (text, marker, field, says) in cases.items():
        said = [line for line in lines if line.startswith(f"{paths[name]}:")]
        assert said, (name, proc.stderr)
        # each problem once, at the field: "file:line:column: field: sentence" (the broken certificate is not
        # said a second time at tls.key; the expiring CA is a problem of its own, at tls.ca)
        at_field = [line for line in said if line.startswith(f"{paths[name]}:{line_of(text, marker)}:")]
        assert len(at_field) == 1, (name, said)
        assert f": {field}: " in at_field[0], (name, at_field[0])
        for phrase in says:
            assert phrase in at_field[0], (name, phrase, at_field[0])
        expected = 2 if name == "expires-before-until" else 1
        assert len(said) == expected, (name, said)

    # the same exposed listener with insecure: true is a valid mission (a lab network)
    lab = tmp_path / "lab.yaml"
    lab.write_text(mission_text(None, listen=[f"tcp/0.0.0.0:{port}"], insecure=True))
    proc = run_cli("validate", str(lab))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"{lab}: valid mission 'secure-transport' (idle, 0 agents)"

    # run refuses at load too, and starts nothing
    proc = run_cli("run", str(paths["missing-certificate"]), "--realtime")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert f"{paths['missing-certificate']}:{line_of(cases['missing-certificate'][0], '    certificate:')}:" \
           in proc.stderr and f"{tmp_path / 'absent.pem'} does not exist" in proc.stderr
    assert "nothing was started" in proc.stderr and "started (" not in proc.stderr
    # a loopback mission told on the command line to listen on every interface
    loopback = tmp_path / "loopback.yaml"
    loopback.write_text(mission_text(None, listen=[f"tcp/127.0.0.1:{free_port()}"], until=1))
    proc = run_cli("run", str(loopback), "--listen", f"tcp/0.0.0.0:{port}", "--realtime")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"eaauvs: listening on tcp/0.0.0.0:{port} reaches beyond loopback"), proc.stderr
    assert "eaauvs keys init" in proc.stderr and "network.insecure: true" in proc.stderr
    assert "started (" not in proc.stderr


# -- 6. keys on the command line ------------------------------------------------------------------------


def test_keys_init_then_show_names_cn_expiry_and_key_type_and_a_second_init_refuses(tmp_path):
    directory = tmp_path / "keys"
    made = run_cli("keys", "init", str(directory))
    assert made.returncode == 0, made.stderr
    assert (directory / "vehicle.pem").is_file() and (directory / "operator.sign.pub").is_file()
    assert str(directory / "ca.key") in made.stdout.splitlines()
    shown = run_cli("keys", "show", str(directory / "vehicle.pem"), str(directory / "operator.sign.pub"))
    assert shown.returncode == 0, shown.stderr
    vehicle, operator = shown.stdout.split("\n\n")
    expiry = certificate_expiry(directory / "vehicle.pem")
    assert abs(expiry - dt.datetime.now(dt.timezone.utc) - dt.timedelta(days=365)) < dt.timedelta(minutes=10)
    assert vehicle.splitlines()[:2] == [f"{directory / 'vehicle.pem'}:", "certificate"]
    for line in ("  subject CN: vehicle", "  issuer CN:  EAAUVS local CA",
                 f"  not after:  {expiry.isoformat().replace('+00:00', 'Z')}", "  key:        ECDSA P-256",
                 "  SANs:       DNS:localhost, IP:127.0.0.1"):
        assert line in vehicle.splitlines(), (line, vehicle)
    assert operator.splitlines()[:2] == [f"{directory / 'operator.sign.pub'}:", "Ed25519 public key"]
    assert operator.splitlines()[2].startswith("  fingerprint: SHA256:")

    before = {p.name: p.read_bytes() for p in directory.iterdir()}
    again = run_cli("keys", "init", str(directory))
    assert again.returncode == 2 and "Traceback" not in again.stderr, again.stderr
    assert f"eaauvs: {directory} already holds ca.pem, ca.key" in again.stderr
    assert "refusing to overwrite" in again.stderr and "--force" in again.stderr, again.stderr
    assert {p.name: p.read_bytes() for p in directory.iterdir()} == before  # nothing was touched


# -- 7. insecure on purpose -----------------------------------------------------------------------------


def run_simulated(mission: Mission, registry: Registry, record: Path) -> str:
    runtime = Runtime(mission, registry, record=record, handle_signals=False)
    return asyncio.run(runtime.run()).status


def test_insecure_listening_beyond_loopback_raises_a_network_insecure_warning_at_start(tmp_path, registry):
    exposed = f"tcp/0.0.0.0:{free_port()}"  # binds every interface
    lab = load(tmp_path / "lab.yaml", mission_text(None, listen=[exposed], insecure=True, until=1), registry)
    assert run_simulated(lab, registry, tmp_path / "lab.mcap") == "succeeded"
    warned = [e for e in recorded_events(tmp_path / "lab.mcap") if e["kind"] == "network.insecure"]
    assert len(warned) == 1, warned
    event = warned[0]
    assert (event["severity"], event["source"], event["t"], event["data"]) == (
        "warning", "runtime", 0.0, {"endpoints": [exposed]})
    assert exposed in event["text"] and "without TLS and authentication" in event["text"]
    topics = {m.topic for m in iter_messages(tmp_path / "lab.mcap") if m.topic.endswith("/event/network")}
    assert topics == {f"{ROOT}/event/network"}

    # the control: insecure: true on loopback only says nothing
    quiet = load(tmp_path / "quiet.yaml", mission_text(None, listen=[f"tcp/127.0.0.1:{free_port()}"],
                                                       insecure=True, until=1), registry)
    assert run_simulated(quiet, registry, tmp_path / "quiet.mcap") == "succeeded"
    assert not [e for e in recorded_events(tmp_path / "quiet.mcap") if e["kind"] == "network.insecure"]


def test_the_command_line_cannot_run_a_mission_past_its_certificate_or_on_a_host_it_does_not_name(tmp_path):
    """What the loader checks in the file holds for what actually runs: ``--until`` past the certificate's
    expiry, and a TLS listener on an address the vehicle's certificate does not name, are refused."""
    short = tmp_path / "short"
    init_keys(short, days=1)
    path = tmp_path / "m.yaml"
    path.write_text(mission_text(short, listen=[tls_endpoint()], until=60))
    proc = run_cli("run", str(path), "--until", "200000", "--no-progress")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "before the mission's end (200000 s from now)" in proc.stderr, proc.stderr
    port = free_port()
    path.write_text(mission_text(short, listen=[f"tls/10.11.12.13:{port}"], until=60))
    proc = run_cli("validate", str(path))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    line = next(ln for ln in proc.stderr.splitlines() if "10.11.12.13" in ln)
    assert ": network.listen[0]: " in line and "is valid for localhost, 127.0.0.1, not 10.11.12.13" in line, line
    assert "eaauvs keys init DIR --host 10.11.12.13" in line
