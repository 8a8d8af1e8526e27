"""Signed operator commands: each check of the verifier, with real Ed25519 keys from ``eaauvs keys init``.

The clock is a variable here (``wall``), so ages and windows are exact.
"""

from __future__ import annotations

import base64
import json

import pytest

from eaauvs.commands import Commander, CommandRefused, CommandVerifier, Signer, signed_bytes
from eaauvs._messages import Acknowledge, SignedCommand
from eaauvs._pki import load_signing_key, load_verify_key

S = 1_000_000_000
T0 = 1_800_000_000 * S  # the mission's start, UNIX ns


@pytest.fixture
def parties(keys):
    wall = {"now": T0}
    clock = lambda: wall["now"]  # noqa: E731
    verifier = CommandVerifier("rov1", [
        Commander("pilot", "operator", load_verify_key(keys / "operator.sign.pub")),
        Commander("deck", "viewer", load_verify_key(keys / "viewer.sign.pub")),
    ], window_s=5.0, not_before_ns=T0, wall_ns=clock)
    pilot = Signer("pilot", load_signing_key(keys / "operator.sign.key"), wall_ns=clock)
    deck = Signer("deck", load_signing_key(keys / "viewer.sign.key"), wall_ns=clock)
    return wall, verifier, pilot, deck


ACK = Acknowledge(t=0.0, by="pilot", limits=["max_depth"])


def refused(verifier: CommandVerifier, cmd: SignedCommand, key: str | None = None) -> str:
    with pytest.raises(CommandRefused) as info:
        verifier.check(cmd, key)
    return str(info.value)


def test_a_signed_command_is_accepted_once_with_its_body(parties):
    wall, verifier, pilot, _ = parties
    wall["now"] += S
    cmd = pilot.sign("rov1", "ack", ACK)
    accepted = verifier.check(cmd, "ack")
    assert (accepted.signer, accepted.role, accepted.command) == ("pilot", "operator", "ack")
    assert accepted.body == ACK
    # the same bytes again: a replay
    assert "replayed or older: sequence number" in refused(verifier, cmd, "ack")
    # the next one, even within the same nanosecond, has a higher sequence number
    assert verifier.check(pilot.sign("rov1", "ack", ACK), "ack").seq == cmd.seq + 1


def test_a_replayed_older_sequence_number_is_refused(parties):
    wall, verifier, pilot, _ = parties
    wall["now"] += S
    first = pilot.sign("rov1", "ack", ACK)
    second = pilot.sign("rov1", "ack", ACK)
    verifier.check(second)
    assert f"sequence number {first.seq} is not above {second.seq}" in refused(verifier, first)


def test_stale_and_future_dated_commands_are_refused(parties):
    wall, verifier, pilot, _ = parties
    wall["now"] += 10 * S
    cmd = pilot.sign("rov1", "ack", ACK)
    wall["now"] += 5 * S + 1
    assert refused(verifier, cmd).startswith("stale: sent 5.0 s ago")
    wall["now"] = T0 + 10 * S
    ahead = Signer("pilot", pilot._key, wall_ns=lambda: T0 + 16 * S).sign("rov1", "ack", ACK)
    assert refused(verifier, ahead).startswith("future-dated: sent 6.0 s ahead")
    # within the window on either side: accepted
    wall["now"] = T0 + 14 * S
    assert verifier.check(ahead).signer == "pilot"


def test_a_command_signed_before_the_mission_started_is_refused(parties):
    wall, verifier, pilot, _ = parties
    earlier = Signer("pilot", pilot._key, wall_ns=lambda: T0 - 2 * S).sign("rov1", "ack", ACK)
    wall["now"] = T0 + S
    assert "before this mission started" in refused(verifier, earlier)


def test_unknown_signer_bad_signature_and_altered_fields_are_refused(parties, keys):
    wall, verifier, pilot, _ = parties
    wall["now"] += S
    stranger = Signer("mallory", load_signing_key(keys / "operator.sign.key"), wall_ns=lambda: wall["now"])
    assert "unknown signer 'mallory'" in refused(verifier, stranger.sign("rov1", "ack", ACK))
    # the pilot's name, another key (the vehicle's)
    impostor = Signer("pilot", load_signing_key(keys / "vehicle.sign.key"), wall_ns=lambda: wall["now"])
    assert refused(verifier, impostor.sign("rov1", "ack", ACK)).startswith("bad signature")
    good = pilot.sign("rov1", "ack", ACK)
    for field, value in [("body", ACK.model_copy(update={"limits": []}).model_dump_json()),
                         ("seq", good.seq + 1000), ("sent_ns", good.sent_ns + 1), ("signer", "deck")]:
        text = refused(verifier, good.model_copy(update={field: value}))
        assert text.startswith("bad signature"), (field, text)
    assert refused(verifier, good.model_copy(update={"signature": "!" * 88})).startswith("bad signature")
    verifier.check(good)  # the untouched one still passes


def test_a_command_cannot_be_redirected_to_another_vehicle_or_command(parties):
    wall, verifier, pilot, _ = parties
    wall["now"] += S
    assert "addressed to vehicle 'rov2'" in refused(verifier, pilot.sign("rov2", "ack", ACK))
    assert "signed as 'ack' but sent on operator/abort" in refused(verifier, pilot.sign("rov1", "ack", ACK), "abort")
    # the vehicle is inside the signature too: rewriting it breaks the signature
    forged = pilot.sign("rov2", "ack", ACK).model_copy(update={"vehicle": "rov1"})
    assert refused(verifier, forged).startswith("bad signature")


def test_a_viewer_commands_nothing(parties):
    wall, verifier, _, deck = parties
    wall["now"] += S
    assert "'deck' has the role 'viewer', which may not send 'ack'" in refused(verifier, deck.sign("rov1", "ack", ACK))


def test_a_malformed_body_is_refused_strictly_and_does_not_advance_the_sequence(parties):
    wall, verifier, pilot, _ = parties
    wall["now"] += S
    for body, where in [('{"t": 0.0, "by": "pilot", "limits": "max_depth"}', "limits"),
                        ('{"t": "0", "by": "pilot"}', "t"),
                        ('{"t": 0.0, "by": "pilot", "extra": 1}', "extra"),
                        ("not json", "body")]:
        text = refused(verifier, pilot.sign("rov1", "ack", body))
        assert text.startswith(f"malformed ack body: {where}"), text
    assert "unknown command 'launch'" in refused(verifier, pilot.sign("rov1", "launch", ACK))
    assert "pilot" not in verifier.last_seq  # nothing refused moved the sequence on
    assert verifier.check(pilot.sign("rov1", "ack", ACK)).signer == "pilot"


def test_the_signed_bytes_are_a_plain_json_array_any_client_can_build(keys):
    """What a client in another language signs: the documented array, no spaces, ASCII escapes."""
    key = load_signing_key(keys / "operator.sign.key")
    cmd = Signer("pilot", key, wall_ns=lambda: T0).sign("rov1", "ack", '{"t":0.0,"by":"pïlot"}')
    text = json.dumps(["eaauvs-command/1", "rov1", "ack", "pilot", cmd.seq, T0, '{"t":0.0,"by":"pïlot"}'],
                      separators=(",", ":"), ensure_ascii=True).encode()
    assert signed_bytes("rov1", "ack", "pilot", cmd.seq, T0, cmd.body) == text
    load_verify_key(keys / "operator.sign.pub").verify(base64.b64decode(cmd.signature), text)  # raises if not
