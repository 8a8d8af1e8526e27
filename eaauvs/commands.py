"""End-to-end authenticated operator commands: who may command the vehicle, and how that is checked.

Transport security (TLS, access control) ends at each Zenoh hop; a router in between sees plaintext
and could forge or replay. So an operator command carries its own proof: the sender signs it with its
Ed25519 key (:class:`Signer`), and the vehicle's interface agent checks it (:class:`CommandVerifier`)
against the public keys the mission names for each role before anything on the vehicle acts on it.

A :class:`~eaauvs._messages.SignedCommand` is refused, with a reason, when:

- it names another vehicle;
- its signer is not one the mission names;
- its signature does not verify over :func:`signed_bytes` (any field changed, or another key);
- the signer's role does not allow the command (a viewer commands nothing);
- it was signed before this mission started (a command of an earlier mission, replayed);
- it was sent more than ``window_s`` before or after the vehicle's wall clock reads now;
- its sequence number is not above the last one accepted from that signer (a replay, or older);
- its body is not the command's model, read strictly.

The time checks read the wall clock (UNIX time) on purpose, even on the simulated clock: they compare
two computers' clocks, not mission time. The sequence number is only advanced by a command that passes
every check, so a forger cannot push a signer's sequence forward.
"""

from __future__ import annotations

import base64
import binascii
import json
import time
from dataclasses import dataclass
from typing import Callable, Literal

import pydantic
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from ._errors import CommandRefused
from ._messages import Acknowledge, Message, SignedCommand
from ._pki import load_verify_key
from .operator_messages import Axes, BehaviourCommand, ControlRequest, Heartbeat, MissionCommand, ParamChange, SkipTask

__all__ = [
    "SIGNATURE_DOMAIN", "COMMAND_MODELS", "ROLE_COMMANDS", "Role", "Commander", "Signer", "CommandVerifier",
    "Accepted", "CommandRefused", "signed_bytes", "load_verify_key",
]

SIGNATURE_DOMAIN = "eaauvs-command/1"
NS_PER_S = 1_000_000_000

Role = Literal["operator", "viewer", "vehicle"]

#: The command models by name: ``operator/<name>`` carries a SignedCommand whose body is this model.
COMMAND_MODELS: dict[str, type[Message]] = {
    "ack": Acknowledge, "mission": MissionCommand, "skip": SkipTask, "behaviour": BehaviourCommand,
    "param": ParamChange, "control": ControlRequest, "heartbeat": Heartbeat, "axes": Axes,
}

#: What each role may command (None: every command).
ROLE_COMMANDS: dict[str, frozenset[str] | None] = {"operator": None, "viewer": frozenset(), "vehicle": frozenset()}


def signed_bytes(vehicle: str, command: str, signer: str, seq: int, sent_ns: int, body: str) -> bytes:
    """The bytes an Ed25519 signature covers: a JSON array, so a client in any language can build them.

    ``["eaauvs-command/1", vehicle, command, signer, seq, sent_ns, body]`` with no spaces and ASCII
    escapes; the domain string keeps a signature made for anything else from verifying here.
    """
    return json.dumps([SIGNATURE_DOMAIN, vehicle, command, signer, seq, sent_ns, body],
                      separators=(",", ":"), ensure_ascii=True).encode("ascii")


class Signer:
    """Signs commands as ``name`` with an Ed25519 private key.

    Sequence numbers start at the wall clock's UNIX time in ns and increase by at least one per
    command, so a signer that restarts never repeats one it used before (unless its clock goes back).
    """

    def __init__(self, name: str, key: Ed25519PrivateKey, wall_ns: Callable[[], int] = time.time_ns) -> None:
        self.name = name
        self._key = key
        self._wall_ns = wall_ns
        self._seq = 0

    def sign(self, vehicle: str, command: str, body: Message | str) -> SignedCommand:
        text = body if isinstance(body, str) else body.model_dump_json()
        now = self._wall_ns()
        self._seq = max(self._seq + 1, now)
        signature = self._key.sign(signed_bytes(vehicle, command, self.name, self._seq, now, text))
        return SignedCommand(vehicle=vehicle, command=command, signer=self.name, seq=self._seq, sent_ns=now,
                             body=text, signature=base64.b64encode(signature).decode("ascii"))


@dataclass(frozen=True)
class Commander:
    """One signer the mission names: its name, role and public key."""

    name: str
    role: Role
    key: Ed25519PublicKey


@dataclass(frozen=True)
class Accepted:
    """A command that passed every check: who sent it, and its body as its model."""

    signer: str
    role: str
    command: str
    seq: int
    body: Message


class CommandVerifier:
    """Checks signed commands for one vehicle against the mission's commanders.

    ``not_before_ns``: UNIX time in ns before which no command is accepted (the mission's start).
    """

    def __init__(self, vehicle: str, commanders: list[Commander], *, window_s: float = 5.0,
                 not_before_ns: int | None = None, wall_ns: Callable[[], int] = time.time_ns) -> None:
        self.vehicle = vehicle
        self.commanders = {c.name: c for c in commanders}
        self.window_ns = int(window_s * NS_PER_S)
        self.wall_ns = wall_ns
        self.not_before_ns = wall_ns() if not_before_ns is None else not_before_ns
        self.last_seq: dict[str, int] = {}

    def check(self, cmd: SignedCommand, key_command: str | None = None) -> Accepted:
        """The command as accepted, or :class:`CommandRefused` with the reason.

        ``key_command``: the ``<command>`` of the key it arrived on, which must match the signed one.
        """
        if cmd.vehicle != self.vehicle:
            raise CommandRefused(f"addressed to vehicle {cmd.vehicle!r}, not {self.vehicle!r}")
        if key_command is not None and key_command != cmd.command:
            raise CommandRefused(f"signed as {cmd.command!r} but sent on operator/{key_command}")
        commander = self.commanders.get(cmd.signer)
        if commander is None:
            raise CommandRefused(f"unknown signer {cmd.signer!r}: the mission's network.commanders does not name it")
        try:
            signature = base64.b64decode(cmd.signature, validate=True)
            commander.key.verify(signature, signed_bytes(cmd.vehicle, cmd.command, cmd.signer, cmd.seq,
                                                         cmd.sent_ns, cmd.body))
        except (InvalidSignature, binascii.Error, ValueError):
            raise CommandRefused(f"bad signature: not signed by {cmd.signer!r}'s key, or altered on the way") from None
        allowed = ROLE_COMMANDS.get(commander.role, frozenset())
        if allowed is not None and cmd.command not in allowed:
            raise CommandRefused(f"{cmd.signer!r} has the role {commander.role!r}, which may not send {cmd.command!r}")
        if cmd.sent_ns < self.not_before_ns:
            raise CommandRefused(f"signed {(self.not_before_ns - cmd.sent_ns) / NS_PER_S:.1f} s before this mission "
                                 "started: a command of an earlier mission")
        now = self.wall_ns()
        age_s = (now - cmd.sent_ns) / NS_PER_S
        if now - cmd.sent_ns > self.window_ns:
            raise CommandRefused(f"stale: sent {age_s:.1f} s ago, more than the {self.window_ns / NS_PER_S:g} s window")
        if cmd.sent_ns - now > self.window_ns:
            raise CommandRefused(f"future-dated: sent {-age_s:.1f} s ahead of the vehicle's clock, more than the "
                                 f"{self.window_ns / NS_PER_S:g} s window")
        last = self.last_seq.get(cmd.signer)
        if last is not None and cmd.seq <= last:
            raise CommandRefused(f"replayed or older: sequence number {cmd.seq} is not above {last}, the last "
                                 f"accepted from {cmd.signer!r}")
        model = COMMAND_MODELS.get(cmd.command)
        if model is None:
            raise CommandRefused(f"unknown command {cmd.command!r}: expected one of {', '.join(sorted(COMMAND_MODELS))}")
        try:
            body = model.model_validate_json(cmd.body, strict=True)
        except pydantic.ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first.get("loc", ())) or "body"
            raise CommandRefused(f"malformed {cmd.command} body: {where}: {first['msg']}") from None
        self.last_seq[cmd.signer] = cmd.seq
        return Accepted(cmd.signer, commander.role, cmd.command, cmd.seq, body)
