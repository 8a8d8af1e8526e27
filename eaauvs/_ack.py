"""``eaauvs ack``: acknowledge a vehicle's latched safety responses from the command line, and say the answer.

The operator's side of the safety envelope's acknowledgement (``agents/safety/``). It connects to a
running mission over Zenoh (TLS with this operator's certificate when the endpoint is ``tls/``), waits
until the mission's interface agent subscribes to ``eaauvs/<vehicle>/operator/ack`` (Zenoh's matching
status: no sleep, no guess), publishes one :class:`~eaauvs._messages.Acknowledge` signed with the
operator's Ed25519 key (:mod:`eaauvs.commands`), and waits for the answers: the interface agent's
``operator/reply`` (a refusal, such as an unknown signer, is exit 1 with its reason), then the
envelope's ``safety.acknowledged`` (exit 0) or ``safety.ack_refused`` with its reasons (exit 1). No
answer within the timeout is exit 1 with a sentence, never a hang.

The keys are those ``eaauvs keys init DIR`` makes: ``DIR/<role>.sign.key`` signs; ``DIR/ca.pem``,
``DIR/<role>.pem`` and ``DIR/<role>.key`` secure the link.
"""

from __future__ import annotations

import queue
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh
from pydantic import ValidationError

from .commands import Signer
from ._errors import NetworkError
from ._messages import Acknowledge, Event, OperatorReply
from ._mission import NAME_PATTERN, NetworkSpec, TlsSpec
from ._network import SECURE_PROTOCOLS, endpoint_host, open_session, zenoh_config
from ._pki import load_signing_key

__all__ = ["AckResult", "acknowledge", "operator_network"]

ANSWERS = ("safety.acknowledged", "safety.ack_refused")


@dataclass
class AckResult:
    ok: bool
    text: str


def operator_network(connect: list[str], keys: Path, role: str) -> NetworkSpec:
    """A console's network section: a Zenoh client (it reaches a vehicle directly or through a router; two
    peers joined only through a router exchange nothing), connecting only, with ``keys``' certificates for
    ``tls/`` endpoints."""
    tls = None
    if any(endpoint_host(ep)[0] in SECURE_PROTOCOLS for ep in connect):
        tls = TlsSpec(ca=keys / "ca.pem", certificate=keys / f"{role}.pem", key=keys / f"{role}.key")
        for path in (tls.ca, tls.certificate, tls.key):
            if not path.is_file():
                raise NetworkError(f"{path} does not exist: a tls/ endpoint needs the CA and the {role}'s "
                                   f"certificate and key in {keys} (eaauvs keys init {keys})")
    return NetworkSpec(mode="client", listen=[], connect=connect, tls=tls)


def acknowledge(vehicle: str, connect: list[str], keys: Path, limits: list[str], text: str = "",
                timeout: float = 10.0, *, signer_name: str | None = None, role: str = "operator") -> AckResult:
    """Send one signed acknowledgement to ``vehicle`` through the peers at ``connect``; the answer."""
    if not re.match(NAME_PATTERN, vehicle):
        raise NetworkError(f"{vehicle!r} is not a vehicle name (letters, digits, '_', '.', '-')")
    name = signer_name or role
    if not re.match(NAME_PATTERN, name):
        raise NetworkError(f"{name!r} is not a signer name (letters, digits, '_', '.', '-')")
    if not re.match(NAME_PATTERN, role):
        raise NetworkError(f"{role!r} is not a role name (letters, digits, '_', '.', '-')")
    signer = Signer(name, load_signing_key(keys / f"{role}.sign.key"))
    try:
        ack = Acknowledge(t=0.0, by=name, limits=limits, text=text)
    except ValidationError as exc:
        raise NetworkError(f"not a valid acknowledgement: {exc.errors()[0]['msg']}") from None
    root = f"eaauvs/{vehicle}"
    answers: queue.Queue[Event | OperatorReply] = queue.Queue()

    def on_event(sample: zenoh.Sample) -> None:  # a Zenoh thread
        try:
            ev = Event.model_validate_json(sample.payload.to_bytes())
        except ValidationError:
            return
        if ev.kind in ANSWERS and ev.data.get("by") == name:
            answers.put(ev)

    def on_reply(sample: zenoh.Sample) -> None:  # a Zenoh thread
        try:
            reply = OperatorReply.model_validate_json(sample.payload.to_bytes())
        except ValidationError:
            return
        if reply.command == "ack" and reply.signer == name and not reply.accepted:
            answers.put(reply)

    spec = operator_network(connect, keys, role)
    zenoh_config(spec)  # a malformed endpoint is bad input (exit 2), not an absent mission
    try:
        session = open_session(spec)
    except NetworkError as exc:  # a client that reaches no peer: the mission is not there (or refuses us)
        return AckResult(False, f"nothing answers at {', '.join(connect)} (is the mission running? do the "
                                f"certificates match?): {exc}")
    try:
        session.declare_subscriber(f"{root}/event/safety", on_event)
        session.declare_subscriber(f"{root}/operator/reply", on_reply)
        publisher = session.declare_publisher(f"{root}/operator/ack",
                                              congestion_control=zenoh.CongestionControl.BLOCK)
        matched = threading.Event()

        def on_matching(status: object) -> None:
            if getattr(status, "matching", False):
                matched.set()

        publisher.declare_matching_listener(on_matching)  # undeclared with the session
        if publisher.matching_status.matching:
            matched.set()
        deadline = time.monotonic() + timeout
        if not matched.wait(timeout):
            return AckResult(False, f"no interface agent of vehicle {vehicle!r} subscribes to {root}/operator/ack "
                                    f"through {', '.join(connect)} within {timeout:g} s (is its mission running, "
                                    f"with a 'safety' section? do the certificates match?)")
        # The answer reaches this session once the mission's bus has seen its subscribers; should the first
        # answer have left before that news arrived, the answer to a second acknowledgement does not (a
        # repeated one is harmless: what the first released is no longer latched). Each is signed anew,
        # with its own sequence number, so the second is not a replay.
        sn = 0
        for attempt in range(2):
            sn += 1
            publisher.put(signer.sign(vehicle, "ack", ack).model_dump_json(),
                          source_info=zenoh.SourceInfo(publisher.id, sn))  # names this session as the sender
            left = max(0.0, deadline - time.monotonic())
            try:
                answer = answers.get(timeout=left if attempt else min(2.0, left))
            except queue.Empty:
                continue
            if isinstance(answer, OperatorReply):
                return AckResult(False, f"the vehicle refused the acknowledgement: {answer.reason}")
            return AckResult(answer.kind == "safety.acknowledged", answer.text)
        return AckResult(False, f"the safety envelope of {vehicle!r} did not answer within {timeout:g} s")
    finally:
        session.close()
