"""The local PKI: files, modes, names, chains and expiry; describe(); errors; and mutual TLS in real Zenoh sessions."""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import os
import threading
from pathlib import Path

import pytest
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec, ed25519
from cryptography.x509 import verification
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from eaauvs._pki import (CA_NAME, PkiError, certificate_expiry, check_issued_by, check_key_pair, describe, init_keys,
                        load_certificate, load_private_key, load_signing_key, load_verify_key)

from conftest import free_port

ROLES = ("vehicle", "operator", "viewer")
SUFFIXES = (".pem", ".key", ".sign.key", ".sign.pub")
PRIVATE = ("ca.key", *(f"{r}{s}" for r in ROLES for s in (".key", ".sign.key")))
WAIT_S = 5.0  # upper bound on waiting for something that must happen
ABSENCE_S = 1.5  # how long something that must not happen is given to happen


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("keys") / "pki"
    init_keys(directory, days=30)
    return directory


def cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def common_name(c: x509.Certificate) -> str:
    return c.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value


# --- files ---------------------------------------------------------------------------------------


def test_init_keys_writes_the_ca_and_four_files_per_role(tmp_path: Path) -> None:
    written = init_keys(tmp_path / "pki")
    expected = ["ca.pem", "ca.key", *(f"{r}{s}" for r in ROLES for s in SUFFIXES)]
    assert [p.name for p in written] == expected
    assert sorted(p.name for p in (tmp_path / "pki").iterdir()) == sorted(expected)


def test_private_keys_are_0600_and_public_files_not_writable_by_others(keys: Path) -> None:
    for path in keys.iterdir():
        mode = path.stat().st_mode & 0o777
        if path.name in PRIVATE:
            assert mode == 0o600, path.name
        else:
            assert mode & 0o022 == 0, path.name


def test_each_role_certificate_names_the_role_and_is_issued_by_the_ca(keys: Path) -> None:
    ca = cert(keys / "ca.pem")
    assert common_name(ca) == CA_NAME
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for role in ROLES:
        c = cert(keys / f"{role}.pem")
        assert common_name(c) == role
        assert c.issuer == ca.subject
        c.verify_directly_issued_by(ca)
        assert not c.extensions.get_extension_for_class(x509.BasicConstraints).value.ca


def test_the_vehicle_certificate_verifies_as_a_server_for_localhost_and_127_0_0_1(keys: Path) -> None:
    store = verification.Store([cert(keys / "ca.pem")])
    vehicle = cert(keys / "vehicle.pem")
    for name in (x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))):
        chain = verification.PolicyBuilder().store(store).build_server_verifier(name).verify(vehicle, [])
        assert chain[-1] == cert(keys / "ca.pem")
    usages = vehicle.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert set(usages) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}


def client_verifier(ca: x509.Certificate) -> verification.ClientVerifier:
    """WebPKI's client checks as rustls (Zenoh) makes them: a client certificate needs no subjectAltName."""
    ee = verification.ExtensionPolicy.webpki_defaults_ee().may_be_present(
        x509.SubjectAlternativeName, verification.Criticality.AGNOSTIC, None)
    return (verification.PolicyBuilder().store(verification.Store([ca]))
            .extension_policies(ca_policy=verification.ExtensionPolicy.webpki_defaults_ca(), ee_policy=ee)
            .build_client_verifier())


def test_every_role_certificate_verifies_as_a_client(keys: Path) -> None:
    verifier = client_verifier(cert(keys / "ca.pem"))
    for role in ROLES:
        assert verifier.verify(cert(keys / f"{role}.pem"), []).chain[-1] == cert(keys / "ca.pem")


def test_client_certificates_are_for_client_authentication_only(keys: Path) -> None:
    for role in ("operator", "viewer"):
        c = cert(keys / f"{role}.pem")
        assert list(c.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value) == [
            ExtendedKeyUsageOID.CLIENT_AUTH]
        with pytest.raises(x509.ExtensionNotFound):
            c.extensions.get_extension_for_class(x509.SubjectAlternativeName)


def test_a_certificate_from_another_ca_does_not_verify(keys: Path, tmp_path: Path) -> None:
    init_keys(tmp_path / "other")  # same CA name, another key
    with pytest.raises(verification.VerificationError):
        client_verifier(cert(keys / "ca.pem")).verify(cert(tmp_path / "other" / "operator.pem"), [])


def test_expiry_is_days_ahead(tmp_path: Path) -> None:
    before = dt.datetime.now(dt.timezone.utc)
    init_keys(tmp_path, days=7)
    after = dt.datetime.now(dt.timezone.utc)
    for name in ("ca.pem", "vehicle.pem", "operator.pem", "viewer.pem"):
        expiry = certificate_expiry(tmp_path / name)
        assert expiry.tzinfo is not None and expiry.utcoffset() == dt.timedelta(0)
        assert before + dt.timedelta(days=7) - dt.timedelta(seconds=1) <= expiry <= after + dt.timedelta(days=7)
        assert cert(tmp_path / name).not_valid_before_utc <= before


def test_signing_keys_sign_and_verify_per_role(keys: Path) -> None:
    message = b"eaauvs/auv1/operator/command seq=1"
    for role in ROLES:
        signature = load_signing_key(keys / f"{role}.sign.key").sign(message)
        load_verify_key(keys / f"{role}.sign.pub").verify(signature, message)
    other = load_verify_key(keys / "viewer.sign.pub")
    with pytest.raises(Exception):
        other.verify(load_signing_key(keys / "operator.sign.key").sign(message), message)


def test_refuses_to_overwrite_and_writes_nothing(tmp_path: Path) -> None:
    init_keys(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(PkiError, match="refusing to overwrite") as caught:
        init_keys(tmp_path)
    assert "ca.pem" in str(caught.value) and "force=True" in str(caught.value)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_refuses_when_only_one_file_is_in_the_way(tmp_path: Path) -> None:
    (tmp_path / "viewer.sign.pub").write_text("mine")
    with pytest.raises(PkiError, match=r"viewer\.sign\.pub"):
        init_keys(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["viewer.sign.pub"]


def test_force_replaces_every_file_and_restores_the_modes(tmp_path: Path) -> None:
    init_keys(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    (tmp_path / "operator.key").chmod(0o644)
    init_keys(tmp_path, force=True)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after.keys() == before.keys()
    assert all(after[name] != before[name] for name in before)
    assert (tmp_path / "operator.key").stat().st_mode & 0o777 == 0o600


@pytest.mark.parametrize(("kwargs", "says"), [
    ({"roles": ()}, "no roles"),
    ({"roles": ("vehicle", "ca")}, "'ca' cannot be a role"),
    ({"roles": ("vehicle", "vehicle")}, "more than once"),
    ({"roles": ("vehicle", "../x")}, "not usable"),
    ({"roles": ("a", "a.sign")}, "not usable"),
    ({"days": 0}, "at least 1"),
    ({"server_roles": ("router",)}, "'router' is not among the roles"),
    ({"hosts": ()}, "at least one host"),
    ({"hosts": ("localhost", "not a host")}, "'not a host' is neither an IP address nor a DNS name"),
    ({"roles": "vehicle"}, "not the single string 'vehicle'"),
])
def test_bad_requests_are_sentences_and_write_nothing(tmp_path: Path, kwargs: dict, says: str) -> None:
    with pytest.raises(PkiError, match=says):
        init_keys(tmp_path / "pki", **kwargs)
    assert not (tmp_path / "pki").exists()


def test_server_roles_and_hosts_choose_who_carries_which_names(tmp_path: Path) -> None:
    init_keys(tmp_path, roles=("auv1", "auv2", "console"), server_roles=("auv1", "auv2"),
              hosts=("auv1.local", "10.0.0.7"))
    for name in ("auv1", "auv2"):
        sans = cert(tmp_path / f"{name}.pem").extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert sans.get_values_for_type(x509.DNSName) == ["auv1.local"]
        assert sans.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address("10.0.0.7")]
    assert "SANs:       (none)" in describe(tmp_path / "console.pem")


# --- describe ------------------------------------------------------------------------------------


def test_describe_a_role_certificate(keys: Path) -> None:
    text = describe(keys / "vehicle.pem")
    c = cert(keys / "vehicle.pem")
    assert text.splitlines()[:2] == [f"{keys / 'vehicle.pem'}:", "certificate"]
    for line in ("subject CN: vehicle", f"issuer CN:  {CA_NAME}", f"serial:     {c.serial_number:x}",
                 "key:        ECDSA P-256", "SANs:       DNS:localhost, IP:127.0.0.1", "CA:         no",
                 f"not after:  {c.not_valid_after_utc.strftime('%Y-%m-%dT%H:%M:%SZ')}",
                 f"not before: {c.not_valid_before_utc.strftime('%Y-%m-%dT%H:%M:%SZ')}"):
        assert line in text, line


def test_describe_the_ca(keys: Path) -> None:
    text = describe(keys / "ca.pem")
    assert "certificate authority" in text and "CA:         yes" in text
    assert f"subject CN: {CA_NAME}" in text and "SANs:       (none)" in text


def test_describe_keys(keys: Path) -> None:
    assert "ECDSA P-256 private key" in describe(keys / "operator.key")
    private = describe(keys / "operator.sign.key")
    public = describe(keys / "operator.sign.pub")
    assert "Ed25519 private key" in private and "Ed25519 public key" in public
    fingerprint = public.splitlines()[-1].split("fingerprint: ")[1]
    assert fingerprint.startswith("SHA256:") and len(fingerprint) == len("SHA256:") + 64
    assert private.endswith(f"public key fingerprint: {fingerprint}")
    assert fingerprint not in describe(keys / "viewer.sign.pub")


# --- errors --------------------------------------------------------------------------------------


def sentence(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text and "Traceback" not in text and "https://" not in text, text
    return text


@pytest.mark.parametrize("reader", [describe, certificate_expiry, load_certificate, load_private_key,
                                    load_signing_key, load_verify_key])
def test_missing_garbage_damaged_and_directory_files_are_sentences_naming_the_file(
        tmp_path: Path, reader) -> None:
    garbage = tmp_path / "garbage.pem"
    garbage.write_bytes(os.urandom(64) + b"not a key")
    damaged = tmp_path / "damaged.pem"
    damaged.write_text("-----BEGIN CERTIFICATE-----\nbm90IGEgY2VydGlmaWNhdGU=\n-----END CERTIFICATE-----\n")
    other = tmp_path / "other.pem"
    other.write_text("-----BEGIN OPENSSH PRIVATE KEY-----\nAAAA\n-----END OPENSSH PRIVATE KEY-----\n")
    for path, says in ((tmp_path / "absent.pem", "does not exist"), (garbage, "is not a PEM file"),
                       (damaged, "damaged"), (tmp_path, "is a directory")):
        with pytest.raises(PkiError) as caught:
            reader(path)
        assert str(path) in sentence(caught.value) and says in str(caught.value)
        assert caught.value.__cause__ is None


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_an_unreadable_file_is_a_sentence(keys: Path, tmp_path: Path) -> None:
    path = tmp_path / "locked.pem"
    path.write_bytes((keys / "vehicle.pem").read_bytes())
    path.chmod(0)
    with pytest.raises(PkiError, match="cannot read"):
        describe(path)


def test_wrong_kinds_of_file_are_sentences(keys: Path) -> None:
    cases = [
        (load_signing_key, "operator.key", "holds an ECDSA P-256 private key, not an Ed25519 signing key"),
        (load_signing_key, "operator.sign.pub", "holds an Ed25519 public key, not an Ed25519 signing key"),
        (load_signing_key, "operator.pem", "holds a certificate, not an Ed25519 signing key"),
        (load_verify_key, "operator.sign.key", "holds an Ed25519 private key, not an Ed25519 public key"),
        (load_verify_key, "ca.pem", "holds a certificate, not an Ed25519 public key"),
        (certificate_expiry, "operator.sign.pub", "holds an Ed25519 public key, not a certificate"),
        (certificate_expiry, "ca.key", "holds an ECDSA P-256 private key, not a certificate"),
    ]
    for reader, name, says in cases:
        with pytest.raises(PkiError) as caught:
            reader(keys / name)
        assert sentence(caught.value) == f"{keys / name} {says}" + (
            " (a <role>.sign.key file)" if reader is load_signing_key else
            " (a <role>.sign.pub file)" if reader is load_verify_key else "")


def test_the_loaders_return_ed25519_objects(keys: Path) -> None:
    assert isinstance(load_signing_key(keys / "viewer.sign.key"), ed25519.Ed25519PrivateKey)
    assert isinstance(load_verify_key(keys / "viewer.sign.pub"), ed25519.Ed25519PublicKey)


def test_certificate_and_tls_key_loaders(keys: Path) -> None:
    assert common_name(load_certificate(keys / "vehicle.pem")) == "vehicle"
    assert isinstance(load_private_key(keys / "vehicle.key"), ec.EllipticCurvePrivateKey)
    assert isinstance(load_private_key(keys / "vehicle.sign.key"), ed25519.Ed25519PrivateKey)
    with pytest.raises(PkiError, match=r"vehicle\.pem holds a certificate, not a private key$"):
        load_private_key(keys / "vehicle.pem")
    with pytest.raises(PkiError, match=r"vehicle\.key holds an ECDSA P-256 private key, not a certificate$"):
        load_certificate(keys / "vehicle.key")


def test_key_pairs_and_issuers_are_checked(keys: Path, tmp_path: Path) -> None:
    for role in ROLES:
        check_key_pair(keys / f"{role}.pem", keys / f"{role}.key")
        check_issued_by(keys / f"{role}.pem", keys / "ca.pem")
    with pytest.raises(PkiError) as caught:
        check_key_pair(keys / "vehicle.pem", keys / "operator.key")
    assert sentence(caught.value) == (f"{keys / 'operator.key'} is not the private key of the certificate "
                                      f"{keys / 'vehicle.pem'}")
    init_keys(tmp_path / "other")
    with pytest.raises(PkiError, match="was not issued by the certificate authority in"):
        check_issued_by(tmp_path / "other" / "vehicle.pem", keys / "ca.pem")
    with pytest.raises(PkiError, match="is not a certificate authority"):
        check_issued_by(keys / "operator.pem", keys / "vehicle.pem")


# --- mutual TLS in real Zenoh sessions -----------------------------------------------------------


def tls_session(keys: Path, *, listen: str | None = None, connect: str | None = None,
                role: str | None = None, mode: str = "peer", trust: Path | None = None) -> zenoh.Session:
    """A locked-down session: explicit endpoints, no scouting, TLS with mutual authentication.

    ``role`` names the certificate the session presents (none if None), ``trust`` the CA certificate
    it trusts (``keys``'s by default). Both sides must set
    ``enable_mtls``: a connecting side without it does not present its certificate at all.
    """
    settings: dict[str, object] = {
        "mode": mode,
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
        "scouting/delay": 0,  # a peer's open() otherwise sometimes waits 500 ms for nothing
        "listen/endpoints": [listen] if listen else [],
        "connect/endpoints": [connect] if connect else [],
        "transport/link/tls/root_ca_certificate": str(trust or keys / "ca.pem"),
        # A session without a certificate is a plain TLS client: with enable_mtls it would not even try.
        "transport/link/tls/enable_mtls": role is not None,
    }
    if role is not None:
        side = "listen" if listen else "connect"
        settings[f"transport/link/tls/{side}_certificate"] = str(keys / f"{role}.pem")
        settings[f"transport/link/tls/{side}_private_key"] = str(keys / f"{role}.key")
    config = zenoh.Config()
    for key, value in settings.items():
        config.insert_json5(key, json.dumps(value))
    return zenoh.open(config)


class Inbox:
    """Samples a subscriber received, with an event for the first (and, optionally, a shared one)."""

    def __init__(self, shared: threading.Event | None = None) -> None:
        self.payloads: list[bytes] = []
        self.arrived = threading.Event()
        self.shared = shared

    def __call__(self, sample: zenoh.Sample) -> None:
        self.payloads.append(sample.payload.to_bytes())
        self.arrived.set()
        if self.shared is not None:
            self.shared.set()


def matched(publisher: zenoh.Publisher, keep: list) -> threading.Event:
    """An event set once a subscriber matches the publisher; the listener is appended to ``keep``."""
    event = threading.Event()
    keep.append(publisher.declare_matching_listener(lambda status: status.matching and event.set()))
    if publisher.matching_status.matching:
        event.set()
    return event


def test_mtls_admits_the_operator_and_no_one_without_a_certificate_from_the_ca(keys: Path, tmp_path: Path) -> None:
    init_keys(tmp_path / "other")  # another CA, with a certificate named "operator"
    endpoint = f"tls/127.0.0.1:{free_port()}"
    sessions: list[zenoh.Session] = []
    keep: list = []  # subscribers and listeners, alive until the sessions close
    try:
        vehicle = tls_session(keys, listen=endpoint, role="vehicle")
        sessions.append(vehicle)
        commands = Inbox()
        keep.append(vehicle.declare_subscriber("eaauvs/auv1/operator/**", commands))
        # The outsiders connect first, so they have had every chance by the time the operator is through.
        # Both trust the vehicle's CA: what keeps them out is their own (missing or foreign) certificate.
        leaked = threading.Event()
        outsiders = {
            "no certificate": tls_session(keys, connect=endpoint),
            "another CA's operator": tls_session(tmp_path / "other", connect=endpoint, role="operator",
                                                 trust=keys / "ca.pem"),
        }
        sessions += outsiders.values()
        inboxes = {name: Inbox(leaked) for name in outsiders}
        for name, session in outsiders.items():
            keep.append(session.declare_subscriber("eaauvs/auv1/telemetry/**", inboxes[name]))
        operator = tls_session(keys, connect=endpoint, role="operator")
        sessions.append(operator)
        telemetry = Inbox()
        keep.append(operator.declare_subscriber("eaauvs/auv1/telemetry/**", telemetry))

        depth = vehicle.declare_publisher("eaauvs/auv1/telemetry/depth")
        command = operator.declare_publisher("eaauvs/auv1/operator/command")
        assert matched(depth, keep).wait(WAIT_S), "the operator's subscription never reached the vehicle"
        assert matched(command, keep).wait(WAIT_S), "the vehicle's subscription never reached the operator"
        depth.put(b"12.5")
        command.put(b"surface")
        assert telemetry.arrived.wait(WAIT_S) and telemetry.payloads == [b"12.5"]
        assert commands.arrived.wait(WAIT_S) and commands.payloads == [b"surface"]
        assert [link.auth_identifier for link in vehicle.info.links()] == ["operator"]

        # Delivery works (above); the outsiders get nothing in a generous window.
        depth.put(b"12.6")
        assert not leaked.wait(ABSENCE_S), {name: inbox.payloads for name, inbox in inboxes.items()}
        for name, session in outsiders.items():
            assert session.info.peers_zid() == [] and session.info.routers_zid() == [], name
        assert [t.zid for t in vehicle.info.transports()] == [operator.info.zid()]
    finally:
        for session in reversed(sessions):
            session.close()


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost"])
@pytest.mark.parametrize("mode", ["peer", "client"])
def test_the_vehicle_certificate_passes_name_verification(keys: Path, host: str, mode: str) -> None:
    endpoint = f"tls/{host}:{free_port()}"
    vehicle = tls_session(keys, listen=endpoint, role="vehicle")
    try:
        up = threading.Event()
        listener = vehicle.info.declare_transport_events_listener(
            lambda event: event.kind == zenoh.SampleKind.PUT and up.set(), history=True)
        viewer = tls_session(keys, connect=endpoint, role="viewer", mode=mode)
        try:
            assert up.wait(WAIT_S), f"no transport over {endpoint} in {mode} mode"
            assert [link.auth_identifier for link in vehicle.info.links()] == ["viewer"]
        finally:
            listener.undeclare()
            viewer.close()
    finally:
        vehicle.close()
