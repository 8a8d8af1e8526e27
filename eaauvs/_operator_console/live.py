"""The console's side of Zenoh: watch vehicles, and sign and put the operator's commands.

A Zenoh client session (:func:`eaauvs._ack.operator_network`: TLS with the role's certificate for a
``tls/`` endpoint). A client cannot open without a peer to reach, so the link keeps trying, once a
second, and says so on the page until it succeeds. Samples arrive on Zenoh's threads and are handed to
the event loop with ``call_soon_threadsafe`` through two bounded buffers: drop-oldest for streams
(telemetry, truth, representations, health, ...), lossless for events and replies (with a count of
anything refused when full). They are decoded on the loop with the message models, strictly; a malformed
payload is dropped and counted.

Commands: the page asks, :meth:`Link.command` checks the body against the command's model, signs it with
the operator's Ed25519 key (:class:`eaauvs.commands.Signer`), puts it on
``eaauvs/<vehicle>/operator/<command>`` (naming this session as its source), and waits for the
vehicle's ``operator/reply`` with the same signer and sequence number; no reply within
:data:`REPLY_TIMEOUT_S` is said as such.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import pydantic
import zenoh

from .._ack import operator_network
from ..commands import COMMAND_MODELS, ROLE_COMMANDS, Signer
from .._errors import NetworkError
from .._messages import Acknowledge, Message, OperatorReply
from .._network import open_session, zenoh_config
from .state import QUIET_COMMANDS, SUBSCRIBED, route

__all__ = ["Link", "CommandAuth", "load_auth", "REPLY_TIMEOUT_S"]

log = logging.getLogger("eaauvs.console")

REPLY_TIMEOUT_S = 3.0
MATCH_WAIT_S = 2.0
COMMAND_QUEUE = 256
STREAM_BUFFER = 20000
LOSSLESS_BUFFER = 100000


@dataclass
class CommandAuth:
    """Whether and as whom this console commands: ``signer`` is None when it cannot, ``why_not`` says why."""

    signer: Signer | None
    name: str
    role: str
    why_not: str = ""


def load_auth(keys: Path | None, role: str, name: str | None, replay: bool) -> CommandAuth:
    from .._pki import load_signing_key

    who = name or role
    if replay:
        return CommandAuth(None, who, role, "replay: commands are disabled")
    if keys is None:
        return CommandAuth(None, who, role, "no keys: start the console with --keys DIR (eaauvs keys init DIR) to command")
    allowed = ROLE_COMMANDS.get(role, frozenset())
    signer = Signer(who, load_signing_key(keys / f"{role}.sign.key"))
    if allowed is not None and not allowed:
        return CommandAuth(None, who, role, f"the {role} role may only watch: start the console with --role operator")
    return CommandAuth(signer, who, role)


def body_for(command: str, body: dict[str, Any], signer_name: str) -> Message:
    """The command's model from the page's fields (``t`` filled; the vehicle stamps its own clock)."""
    model = COMMAND_MODELS.get(command)
    if model is None:
        raise ValueError(f"unknown command {command!r}: expected one of {', '.join(sorted(COMMAND_MODELS))}")
    fields = {"t": 0.0, **body}
    if model is Acknowledge:
        fields["by"] = signer_name
    try:
        return model.model_validate(fields)
    except pydantic.ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or "body"
        raise ValueError(f"{where}: {first['msg']}") from None


class _Outlet:
    """One command key's publisher, and whether the vehicle's interface agent subscribes (Zenoh's matching
    status, told to the loop)."""

    def __init__(self, session: zenoh.Session, key: str, loop: asyncio.AbstractEventLoop) -> None:
        self.publisher = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        self.matched = asyncio.Event()
        self.loop = loop
        self.listener = self.publisher.declare_matching_listener(self._on_matching)
        if self.publisher.matching_status.matching:
            self.matched.set()

    @property
    def matching(self) -> bool:
        return bool(self.publisher.matching_status.matching)

    def _on_matching(self, status: Any) -> None:  # a Zenoh thread
        try:
            self.loop.call_soon_threadsafe(self.matched.set if status.matching else self.matched.clear)
        except RuntimeError:  # the loop has closed
            pass


@dataclass
class _Pending:
    vehicle: str
    command: str
    request: Any
    sent: float


class Link:
    """The Zenoh session of a live console. ``deliver(what, key, msg)`` runs on the event loop."""

    def __init__(self, connect: list[str], keys: Path | None, role: str, vehicles: list[str],
                 auth: CommandAuth, deliver: Callable[[str, str, Message], None],
                 on_reply: Callable[[str, dict[str, Any]], None]) -> None:
        self.connect = connect
        self.spec = operator_network(connect, keys or Path("."), role)
        zenoh_config(self.spec)  # a malformed endpoint is bad input now, not a retry loop
        self.vehicles = vehicles
        self.auth = auth
        self.deliver = deliver
        self.on_reply = on_reply
        self.session: zenoh.Session | None = None
        self.status = "connecting"
        self.error = ""
        self.peers = 0
        self.malformed = 0
        self.refused = 0
        self.accepted_quiet = 0
        self._streams: deque[tuple[str, bytes]] = deque(maxlen=STREAM_BUFFER)
        self._lossless: deque[tuple[str, bytes]] = deque()
        self._lock = threading.Lock()
        self._scheduled = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._subscribers: list[Any] = []
        self._tokens: dict[str, Any] = {}
        self._publishers: dict[str, _Outlet] = {}
        self._sn = 0
        self._pending: dict[int, _Pending] = {}
        self._queue: asyncio.Queue[tuple[str, str, Message, Any]] = asyncio.Queue(COMMAND_QUEUE)
        self._closed = False

    # -- the session -------------------------------------------------------------------------------

    def link_status(self) -> dict[str, Any]:
        return {"session": self.status, "error": self.error, "peers": self.peers, "endpoints": self.connect,
                "malformed": self.malformed, "refused": self.refused}

    async def run(self) -> None:
        """Open the session (retrying once a second), then watch the peers; closes it when cancelled."""
        self._loop = asyncio.get_running_loop()
        try:
            while self.session is None:
                try:
                    session = await asyncio.to_thread(open_session, self.spec)
                except NetworkError as exc:
                    self.status, self.error = "connecting", f"nothing answers at {', '.join(self.connect)}: {exc}"
                    await asyncio.sleep(1.0)
                    continue
                if self._closed:
                    session.close()
                    return
                self.session = session
                self.status, self.error = "open", ""
                self._declare(session)
                for v in self.vehicles:
                    self.present(v)
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self._sender())
                next_t = time.monotonic()
                while True:
                    self.peers = await asyncio.to_thread(self._count_peers)
                    self._expire_pending()
                    next_t += 0.5
                    await asyncio.sleep(max(0.0, next_t - time.monotonic()))
        finally:
            self.close()

    def _count_peers(self) -> int:
        s = self.session
        if s is None:
            return 0
        try:
            return len(list(s.info.routers_zid())) + len(list(s.info.peers_zid()))
        except zenoh.ZError:
            return 0

    def _declare(self, session: zenoh.Session) -> None:
        roots = [f"eaauvs/{v}" for v in self.vehicles] or ["eaauvs/*"]
        for root in roots:
            for suffix in SUBSCRIBED:
                self._subscribers.append(session.declare_subscriber(f"{root}/{suffix}", self._on_sample))

    def present(self, vehicle: str) -> None:
        """Declare this console to ``vehicle``: a liveliness token ``eaauvs/<vehicle>/operator/alive/<signer>``,
        whose loss (this process killed, or cut off) the interface agent sees within a second and, while this
        operator holds control, answers with the failsafe. Only a console that can command declares one."""
        if self.session is None or self.auth.signer is None or vehicle in self._tokens:
            return
        try:
            self._tokens[vehicle] = self.session.liveliness().declare_token(
                f"eaauvs/{vehicle}/operator/alive/{self.auth.name}")
            for command in COMMAND_MODELS:  # so that the vehicle's subscribers are known before the first click
                self._publisher(vehicle, command)
        except zenoh.ZError as exc:
            log.warning("cannot declare the console's liveliness token for %s: %s", vehicle, exc)

    def close(self) -> None:
        self._closed = True
        s, self.session = self.session, None
        if s is not None:
            try:
                s.close()
            except zenoh.ZError:
                pass

    def _on_sample(self, sample: zenoh.Sample) -> None:  # a Zenoh thread
        key = str(sample.key_expr)
        if "*" in key or "$" in key:
            return
        data = sample.payload.to_bytes()
        cat = key.split("/", 3)[2] if key.count("/") >= 2 else ""
        with self._lock:
            if cat in ("event", "operator"):
                if len(self._lossless) >= LOSSLESS_BUFFER:
                    self.refused += 1
                    return
                self._lossless.append((key, data))
            else:
                self._streams.append((key, data))
            if self._scheduled:
                return
            self._scheduled = True
        loop = self._loop
        if loop is not None:
            try:
                loop.call_soon_threadsafe(self._drain)
            except RuntimeError:  # the loop has closed
                pass

    def _drain(self) -> None:  # the event loop
        with self._lock:
            self._scheduled = False
            lossless, self._lossless = self._lossless, deque()
            streams = list(self._streams)
            self._streams.clear()
        for key, data in (*lossless, *streams):
            r = route(key)
            if r is None:
                continue
            what, model = r
            try:
                msg = model.model_validate_json(data)
            except pydantic.ValidationError:
                self.malformed += 1
                continue
            if what == "reply":
                self._match_reply(key, msg)  # type: ignore[arg-type]
            self.deliver(what, key, msg)

    # -- commands ----------------------------------------------------------------------------------

    def _publisher(self, vehicle: str, command: str) -> _Outlet | None:
        key = f"eaauvs/{vehicle}/operator/{command}"
        out = self._publishers.get(key)
        if out is None and self.session is not None and self._loop is not None:
            out = self._publishers[key] = _Outlet(self.session, key, self._loop)
        return out

    def command(self, vehicle: str, command: str, body: dict[str, Any], request: Any) -> dict[str, Any] | None:
        """Queue one command to sign and put, in the order asked; None when queued, else the local refusal."""
        signer = self.auth.signer
        if signer is None:
            return self._local(command, request, f"not sent: {self.auth.why_not}")
        try:
            msg = body_for(command, body, signer.name)
        except ValueError as exc:
            return self._local(command, request, f"not sent: {exc}")
        if self.session is None:
            return self._local(command, request, f"not sent: the console's Zenoh session is not open "
                                                 f"({self.error or 'connecting'})")
        if self._queue.full():
            return self._local(command, request, "not sent: too many commands waiting to be sent")
        self._queue.put_nowait((vehicle, command, msg, request))
        return None

    def _local(self, command: str, request: Any, reason: str) -> dict[str, Any]:
        return {"t": None, "command": command, "signer": self.auth.name, "seq": None, "accepted": False,
                "reason": reason, "origin": "console", "request": request}

    async def _sender(self) -> None:
        """Signs and puts the queued commands one at a time, so their sequence numbers reach the vehicle in
        order; waits up to :data:`MATCH_WAIT_S` for the vehicle's interface agent to be known to subscribe."""
        while True:
            vehicle, command, msg, request = await self._queue.get()
            out = self._publisher(vehicle, command)
            signer = self.auth.signer
            if out is None or signer is None:
                continue
            if not out.matching:
                try:
                    await asyncio.wait_for(out.matched.wait(), MATCH_WAIT_S)
                except TimeoutError:
                    if command not in QUIET_COMMANDS:
                        self.on_reply(vehicle, self._local(
                            command, request, f"not sent: nothing subscribes to eaauvs/{vehicle}/operator/{command} "
                                              "(is the mission running, with an interface agent? is the link up?)"))
                    continue
            signed = signer.sign(vehicle, command, msg)
            self._sn += 1
            out.publisher.put(signed.model_dump_json(), source_info=zenoh.SourceInfo(out.publisher.id, self._sn))
            self._pending[signed.seq] = _Pending(vehicle, command, request, time.monotonic())

    def _match_reply(self, key: str, reply: OperatorReply) -> None:
        if reply.signer != self.auth.name:
            return
        p = self._pending.pop(reply.seq, None)
        if p is None:
            return
        if p.command in QUIET_COMMANDS and reply.accepted:
            self.accepted_quiet += 1
        # the reply itself is shown through the vehicle's state; tell the page which request it answers
        self.on_reply(p.vehicle, {"request": p.request, "seq": reply.seq, "command": reply.command,
                                  "accepted": reply.accepted, "reason": reply.reason})

    def _expire_pending(self) -> None:
        now = time.monotonic()
        for seq, p in list(self._pending.items()):
            if now - p.sent > REPLY_TIMEOUT_S:
                del self._pending[seq]
                if p.command in QUIET_COMMANDS:
                    continue
                self.on_reply(p.vehicle, {"request": p.request, "seq": seq, "command": p.command, "accepted": False,
                                          "reason": f"no answer from {p.vehicle} within {REPLY_TIMEOUT_S:g} s",
                                          "origin": "console", "timeout": True})
