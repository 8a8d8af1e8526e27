"""An operator's side of one vehicle, for programs: sign and send commands, read the answers and telemetry.

:class:`OperatorClient` opens a Zenoh client session (TLS with the role's certificate for ``tls/``
endpoints, as :func:`eaauvs._ack.operator_network` makes it), declares the liveliness token
``eaauvs/<vehicle>/operator/alive/<signer>`` by which the vehicle notices a console that dies, and sends
each command signed (:class:`~eaauvs.commands.Signer`), naming its session as the sender. ``send`` waits
for the interface agent's :class:`~eaauvs._messages.OperatorReply`; the newest telemetry, authority and
safety state are kept as they arrive. :meth:`keep_alive` sends heartbeats from a thread while the
client holds control. Everything it waits on is an event (Zenoh's matching status, a reply), bounded
by a timeout.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import zenoh
from pydantic import ValidationError

from ._ack import operator_network
from .commands import Signer
from ._messages import Message, OperatorReply
from ._network import open_session
from .operator_messages import AuthorityState, Heartbeat, Telemetry
from ._pki import load_signing_key

__all__ = ["OperatorClient"]


class OperatorClient:
    """Commands one vehicle as ``signer`` with ``keys/<role>.sign.key``."""

    def __init__(self, vehicle: str, connect: list[str], keys: Path, *, role: str = "operator",
                 signer: str | None = None, timeout: float = 10.0) -> None:
        self.vehicle = vehicle
        self.root = f"eaauvs/{vehicle}"
        self.name = signer or role
        self.signer = Signer(self.name, load_signing_key(Path(keys) / f"{role}.sign.key"))
        self.session = open_session(operator_network(connect, Path(keys), role))
        self.lock = threading.Condition()
        self.replies: list[OperatorReply] = []
        self.telemetry: Telemetry | None = None
        self.authority: AuthorityState | None = None
        self.telemetry_count = 0
        self._publishers: dict[str, Any] = {}
        self._sn = 0
        self._alive: threading.Event | None = None
        self._subs = [
            self.session.declare_subscriber(f"{self.root}/operator/reply", self._on(OperatorReply, "replies")),
            self.session.declare_subscriber(f"{self.root}/telemetry", self._on(Telemetry, "telemetry")),
            self.session.declare_subscriber(f"{self.root}/telemetry/authority", self._on(AuthorityState, "authority")),
        ]
        self.token = self.session.liveliness().declare_token(f"{self.root}/operator/alive/{self.name}")
        self.timeout = timeout

    def _on(self, model: type[Message], attr: str) -> Any:
        def callback(sample: zenoh.Sample) -> None:  # a Zenoh thread
            try:
                msg = model.model_validate_json(sample.payload.to_bytes())
            except ValidationError:
                return
            with self.lock:
                if attr == "replies":
                    self.replies.append(msg)  # type: ignore[arg-type]
                else:
                    setattr(self, attr, msg)
                    if attr == "telemetry":
                        self.telemetry_count += 1
                self.lock.notify_all()
        return callback

    def _publisher(self, command: str) -> Any:
        pub = self._publishers.get(command)
        if pub is None:
            pub = self.session.declare_publisher(f"{self.root}/operator/{command}",
                                                 congestion_control=zenoh.CongestionControl.BLOCK)
            matched = threading.Event()
            pub.declare_matching_listener(lambda st: st.matching and matched.set())
            if pub.matching_status.matching:
                matched.set()
            if not matched.wait(self.timeout):
                raise TimeoutError(f"no interface agent of {self.vehicle!r} subscribes to operator/{command}")
            self._publishers[command] = pub
        return pub

    def post(self, command: str, body: Message) -> int:
        """Sign and put one command; its sequence number (no waiting for the answer)."""
        pub = self._publisher(command)
        signed = self.signer.sign(self.vehicle, command, body)
        self._sn += 1
        pub.put(signed.model_dump_json(), source_info=zenoh.SourceInfo(pub.id, self._sn))
        return signed.seq

    def send(self, command: str, body: Message, timeout: float | None = None) -> OperatorReply:
        """Sign and put one command, and wait for the vehicle's answer to it."""
        seq = self.post(command, body)
        with self.lock:
            ok = self.lock.wait_for(lambda: any(r.seq == seq and r.signer == self.name for r in self.replies),
                                    timeout or self.timeout)
            if not ok:
                raise TimeoutError(f"no answer from {self.vehicle!r} to {command}")
            return next(r for r in self.replies if r.seq == seq and r.signer == self.name)

    def wait_for(self, predicate: Any, timeout: float | None = None, what: str = "a condition") -> None:
        """Wait until ``predicate(self)`` holds (checked on every message that arrives)."""
        with self.lock:
            if not self.lock.wait_for(lambda: predicate(self), timeout or self.timeout):
                raise TimeoutError(f"timed out waiting for {what}")

    def keep_alive(self, rate_hz: float = 5.0) -> threading.Event:
        """Send heartbeats from a thread until the returned event is set."""
        stop = threading.Event()

        def run() -> None:
            while not stop.wait(1.0 / rate_hz):
                try:
                    self.post("heartbeat", Heartbeat(t=0.0))
                except (zenoh.ZError, TimeoutError):
                    return
        threading.Thread(target=run, daemon=True, name="heartbeats").start()
        return stop

    def close(self) -> None:
        try:
            self.token.undeclare()
        except zenoh.ZError:
            pass
        self.session.close()

    def __enter__(self) -> "OperatorClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
