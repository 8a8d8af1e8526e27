"""The interface agent: the one door through which an operator commands the vehicle.

Operator commands arrive from remote participants on ``operator/<command>`` as
:class:`~eaauvs.messages.SignedCommand` messages (the bus delivers nothing else there from outside a
vehicle's process). The interface agent checks each one end to end (:mod:`eaauvs.commands`: known
signer, valid Ed25519 signature, the signer's role, a sequence number above the last, sent within the
time window, after this mission started, a body that is the command's model), then:

- accepted: republishes the body in this process on ``command/<command>``, with ``by`` set to the
  authenticated signer and ``t`` to the mission's clock, for the agents that act on it (the safety
  envelope takes ``command/ack``), and raises ``operator.command_accepted``;
- refused: raises ``operator.command_refused`` (warning) with the reason.

Either way it answers on ``operator/reply`` (:class:`~eaauvs.messages.OperatorReply`). Nothing on the
vehicle subscribes to ``operator/**`` but this agent, and remote participants cannot write
``command/**``, so an unsigned or forged command reaches nothing that acts.

The runtime adds this agent (named ``interface``) whenever the mission has something to command: a
``safety`` section or ``network.commanders``. Its commanders come from ``network.commanders``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

from pydantic import Field, PositiveFloat

from eaauvs.agent import Agent, Params
from eaauvs.commands import COMMAND_MODELS, Commander, CommandRefused, CommandVerifier
from eaauvs.messages import OperatorReply, SignedCommand
from eaauvs.pki import load_verify_key

__all__ = ["Interface", "InterfaceParams", "CommanderParams"]


class CommanderParams(Params):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", description="the signer's name in its commands")
    role: Literal["operator", "viewer"] = Field(description="operator: every command; viewer: none")
    public_key: Path = Field(description="its Ed25519 public key (PEM), e.g. operator.sign.pub from eaauvs keys init")


class InterfaceParams(Params):
    commanders: list[CommanderParams] = Field(default_factory=list, description="who may sign commands")
    window_s: PositiveFloat = Field(5.0, description="s; a command sent longer ago, or further ahead, is refused")


class Interface(Agent):
    """Verifies signed operator commands and hands the accepted ones to the vehicle's agents."""

    Params = InterfaceParams
    loop = "event"
    description = "checks signed operator commands (signer, role, sequence, age) and republishes the accepted"

    async def setup(self) -> None:
        ctx = self.ctx
        p: InterfaceParams = self.params  # type: ignore[assignment]
        verifier = ctx.stash.get("verifier")
        if verifier is None:  # kept across restarts: a restart must not forget the sequence numbers seen
            commanders = [Commander(c.name, c.role, load_verify_key(c.public_key)) for c in p.commanders]
            verifier = ctx.stash["verifier"] = CommandVerifier(ctx.vehicle, commanders, window_s=p.window_s,
                                                               not_before_ns=time.time_ns())
        self.verifier: CommandVerifier = verifier
        for name in COMMAND_MODELS:
            ctx.subscribe(f"operator/{name}", SignedCommand, callback=self._on_command)

    async def run(self) -> None:
        await self.ctx.serve()

    def _on_command(self, key: str, cmd: SignedCommand) -> None:
        ctx = self.ctx
        name = key.rsplit("/", 1)[-1]
        now = ctx.now()
        try:
            accepted = self.verifier.check(cmd, name)
        except CommandRefused as exc:
            reason = str(exc)
            ctx.publish("operator/reply", OperatorReply(t=now, command=name, signer=cmd.signer, seq=cmd.seq,
                                                        accepted=False, reason=reason))
            ctx.event("operator.command_refused", f"refused {name} claimed by {cmd.signer!r}: {reason}", "warning",
                      command=name, signer=cmd.signer, seq=cmd.seq, reason=reason)
            return
        body = accepted.body
        update: dict[str, object] = {}
        if "by" in type(body).model_fields:
            update["by"] = accepted.signer
        if "t" in type(body).model_fields:
            update["t"] = now
        if update:
            body = body.model_copy(update=update)
        ctx.publish("operator/reply", OperatorReply(t=now, command=name, signer=accepted.signer, seq=accepted.seq,
                                                    accepted=True))
        ctx.event("operator.command_accepted", f"{name} from {accepted.signer} ({accepted.role})", "info",
                  command=name, signer=accepted.signer, role=accepted.role, seq=accepted.seq)
        ctx.publish(f"command/{name}", body)
