"""Local keys and certificates for a vehicle, its operators and its viewers.

A vehicle at sea has no public certificate authority to lean on, and Zenoh's
defaults are open: anyone who reaches the port can publish a command. This
module makes what the locked-down setup needs, offline, with the
``cryptography`` package:

- a local certificate authority (``ca.pem``, ``ca.key``) that every session
  trusts as its ``root_ca_certificate``;
- for each role a TLS certificate signed by that authority, whose subject
  common name is the role (``vehicle.pem``, ``vehicle.key``, ...). Zenoh's
  access control matches that name (``cert_common_names``), so the name *is*
  the permission. A listening role's certificate carries the host names and
  addresses it is reached at, because Zenoh checks the server's name on
  connect; the others are client certificates for mutual TLS;
- for each role an Ed25519 key pair (``<role>.sign.key``, ``<role>.sign.pub``)
  to sign commands end to end: TLS authenticates the link, not the message,
  and a command may cross a relay.

What Zenoh 1.10 (rustls) asks of these files, as measured: it checks the
server's name against the subjectAltNames only, never the common name (an IP
address name for ``tls/127.0.0.1:PORT``, a DNS name for ``tls/localhost:PORT``);
it honours extended key usage (a server needs serverAuth, a client clientAuth);
ECDSA, Ed25519 and RSA keys all work. A connecting session presents its
certificate only if it too sets ``enable_mtls``. A TLS failure is silent: the
session simply has no peer.

Every key here is ECDSA P-256 or Ed25519, private key files are written with
mode 0600, and nothing is overwritten unless asked. ``describe`` says in a few
lines what a PEM file holds; the loaders turn a missing, unreadable or wrong
file into a sentence that names it.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import ipaddress
import os
import re
from collections.abc import Sequence
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature, UnsupportedAlgorithm
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec, ed448, ed25519, rsa, x448, x25519
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from ._errors import PkiError

__all__ = [
    "PkiError",
    "CA_NAME",
    "init_keys",
    "describe",
    "certificate_expiry",
    "certificate_hosts",
    "load_certificate",
    "load_private_key",
    "check_key_pair",
    "check_issued_by",
    "load_signing_key",
    "load_verify_key",
]


CA_NAME = "EAAUVS local CA"
"""The common name of the certificate authority ``init_keys`` creates."""

_ROLE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]*$")  # no '.': role "a.sign" would clash with a.sign.key
_DNS_NAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
                       r"(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")
_BACKDATE = dt.timedelta(minutes=5)  # tolerate a peer's clock running a little behind
_PEM_BLOCK = re.compile(rb"-----BEGIN ([A-Z0-9 ]+)-----\r?\n(.*?)-----END \1-----", re.DOTALL)

_PrivateKey = ec.EllipticCurvePrivateKey | ed25519.Ed25519PrivateKey


# --- making keys ---------------------------------------------------------------------------------


def init_keys(
    directory: Path,
    *,
    roles: Sequence[str] = ("vehicle", "operator", "viewer"),
    days: int = 365,
    hosts: Sequence[str] = ("localhost", "127.0.0.1"),
    server_roles: Sequence[str] = ("vehicle",),
    force: bool = False,
) -> list[Path]:
    """Create a local CA and, per role, a TLS certificate and an Ed25519 signing key pair.

    ``directory`` is created if needed. The roles in ``server_roles`` (those
    that listen) get ``hosts`` as subject alternative names and may serve and
    connect; the other roles get client certificates. Every certificate is
    valid from now (less a few minutes for clock skew) to ``days`` days from
    now. Returns the paths written, the CA's first. Raises ``PkiError``
    without writing anything if any file exists and ``force`` is false.
    """
    _check_request(roles, days, hosts, server_roles)
    roles = list(roles)
    names = _subject_alt_names(hosts)
    directory = Path(directory)
    targets = [directory / "ca.pem", directory / "ca.key"]
    for role in roles:
        targets += [directory / f"{role}{suffix}" for suffix in (".pem", ".key", ".sign.key", ".sign.pub")]
    if not force:
        present = [p.name for p in targets if p.exists() or p.is_symlink()]
        if present:
            raise PkiError(f"{directory} already holds {', '.join(present)}: refusing to overwrite "
                           f"(pass force=True, or --force to eaauvs keys init, to replace them)")
    try:
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        raise PkiError(f"cannot create the key directory {directory}: {exc.strerror or exc}") from None

    now = dt.datetime.now(dt.timezone.utc).replace(microsecond=0)
    not_before, not_after = now - _BACKDATE, now + dt.timedelta(days=days)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = _ca_certificate(ca_key, not_before, not_after)
    files: list[tuple[Path, bytes, bool]] = [
        (directory / "ca.pem", ca_cert.public_bytes(serialization.Encoding.PEM), False),
        (directory / "ca.key", _private_pem(ca_key), True),
    ]
    for role in roles:
        key = ec.generate_private_key(ec.SECP256R1())
        serves = role in server_roles
        cert = _role_certificate(role, key, ca_key, ca_cert, not_before, not_after, names if serves else None)
        sign_key = ed25519.Ed25519PrivateKey.generate()
        sign_pub = sign_key.public_key().public_bytes(serialization.Encoding.PEM,
                                                      serialization.PublicFormat.SubjectPublicKeyInfo)
        files += [
            (directory / f"{role}.pem", cert.public_bytes(serialization.Encoding.PEM), False),
            (directory / f"{role}.key", _private_pem(key), True),
            (directory / f"{role}.sign.key", _private_pem(sign_key), True),
            (directory / f"{role}.sign.pub", sign_pub, False),
        ]
    for path, data, private in files:
        _write(path, data, private=private, force=force)
    return [path for path, _, _ in files]


def _check_request(roles: Sequence[str], days: int, hosts: Sequence[str], server_roles: Sequence[str]) -> None:
    for what, value in (("roles", roles), ("hosts", hosts), ("server_roles", server_roles)):
        if isinstance(value, (str, bytes)):
            raise PkiError(f"{what} must be a list of names, not the single string {value!r}")
    if not roles:
        raise PkiError("no roles given: name at least one, e.g. vehicle")
    for role in roles:
        if not isinstance(role, str) or not _ROLE.match(role):
            raise PkiError(f"role {role!r} is not usable as a file and certificate name: use letters, digits, "
                           f"'_' or '-', starting with a letter or digit")
        if role == "ca":
            raise PkiError("'ca' cannot be a role: ca.pem and ca.key are the certificate authority's files")
    duplicates = sorted({r for r in roles if list(roles).count(r) > 1})
    if duplicates:
        raise PkiError(f"role {duplicates[0]!r} is given more than once")
    unknown = [r for r in server_roles if r not in roles]
    if unknown:
        raise PkiError(f"server role {unknown[0]!r} is not among the roles {', '.join(roles)}")
    if isinstance(days, bool) or not isinstance(days, int) or days < 1:
        raise PkiError(f"days must be a whole number of days, at least 1 (got {days!r})")
    if any(r in server_roles for r in roles) and not hosts:
        raise PkiError("a listening role needs at least one host name or address for its certificate")


def _subject_alt_names(hosts: Sequence[str]) -> list[x509.GeneralName]:
    names: list[x509.GeneralName] = []
    for host in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host)))
            continue
        except ValueError:
            pass
        try:
            ascii_name = host.encode("idna").decode("ascii")
        except (UnicodeError, AttributeError):
            ascii_name = ""
        if not _DNS_NAME.match(ascii_name):
            raise PkiError(f"host {host!r} is neither an IP address nor a DNS name")
        names.append(x509.DNSName(ascii_name))
    return names


def _ca_certificate(key: ec.EllipticCurvePrivateKey, not_before: dt.datetime,
                    not_after: dt.datetime) -> x509.Certificate:
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, CA_NAME)])
    public = key.public_key()
    return (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(not_before)
        .not_valid_after(not_after)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                     data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                     crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .sign(key, hashes.SHA256())
    )


def _role_certificate(role: str, key: ec.EllipticCurvePrivateKey, ca_key: ec.EllipticCurvePrivateKey,
                      ca_cert: x509.Certificate, not_before: dt.datetime, not_after: dt.datetime,
                      names: list[x509.GeneralName] | None) -> x509.Certificate:
    public = key.public_key()
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH]
    if names is not None:
        usages.insert(0, ExtendedKeyUsageOID.SERVER_AUTH)
    builder = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, role)]))
        .issuer_name(ca_cert.subject)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(not_before)
        .not_valid_after(not_after)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                     data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                     crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
    )
    if names:
        builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
    return builder.sign(ca_key, hashes.SHA256())


def _private_pem(key: _PrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _write(path: Path, data: bytes, *, private: bool, force: bool) -> None:
    mode = 0o600 if private else 0o644
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0) | (0 if force else os.O_EXCL)
    try:
        fd = os.open(path, flags, mode)
        with os.fdopen(fd, "wb") as out:
            os.fchmod(out.fileno(), mode)  # a replaced file would keep its old mode
            out.write(data)
    except FileExistsError:
        raise PkiError(f"{path} appeared while the keys were being written: refusing to overwrite it") from None
    except OSError as exc:
        raise PkiError(f"cannot write {path}: {exc.strerror or exc}") from None


# --- reading keys --------------------------------------------------------------------------------


def _blocks(path: Path) -> list[tuple[str, bytes]]:
    """The PEM blocks of a file as (label, the block's text), or a sentence naming the file."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise PkiError(f"{path} does not exist") from None
    except IsADirectoryError:
        raise PkiError(f"{path} is a directory, not a PEM file") from None
    except OSError as exc:
        raise PkiError(f"cannot read {path}: {exc.strerror or exc}") from None
    blocks = [(m.group(1).decode("ascii"), m.group(0)) for m in _PEM_BLOCK.finditer(data)]
    if not blocks:
        raise PkiError(f"{path} is not a PEM file: it has no -----BEGIN ...----- block")
    return blocks


def _load(path: Path, label: str, text: bytes) -> object:
    """The object a PEM block holds: a certificate, a private key or a public key."""
    if label == "ENCRYPTED PRIVATE KEY":
        raise PkiError(f"{path} holds an encrypted private key: EAAUVS reads only unencrypted keys")
    try:
        if label in ("CERTIFICATE", "X509 CERTIFICATE"):
            return x509.load_pem_x509_certificate(text)
        if label.endswith("PRIVATE KEY"):
            return serialization.load_pem_private_key(text, password=None)
        if label.endswith("PUBLIC KEY"):
            return serialization.load_pem_public_key(text)
    except (ValueError, TypeError, UnsupportedAlgorithm, x509.InvalidVersion):
        raise PkiError(f"{path} has a {label} block that is damaged or of a kind EAAUVS cannot read") from None
    raise PkiError(f"{path} holds a {label} block, not a certificate or a key")


def _first(path: Path) -> object:
    """What the first PEM block of ``path`` holds (a certificate file may carry its chain after it)."""
    path = Path(path)
    return _load(path, *_blocks(path)[0])


def _key_type(key: object) -> str:
    if isinstance(key, (ec.EllipticCurvePrivateKey, ec.EllipticCurvePublicKey)):
        curve = {"secp256r1": "P-256", "secp384r1": "P-384", "secp521r1": "P-521"}.get(key.curve.name, key.curve.name)
        return f"ECDSA {curve}"
    if isinstance(key, (ed25519.Ed25519PrivateKey, ed25519.Ed25519PublicKey)):
        return "Ed25519"
    if isinstance(key, (ed448.Ed448PrivateKey, ed448.Ed448PublicKey)):
        return "Ed448"
    if isinstance(key, (rsa.RSAPrivateKey, rsa.RSAPublicKey)):
        return f"RSA {key.key_size}-bit"
    if isinstance(key, (x25519.X25519PrivateKey, x25519.X25519PublicKey)):
        return "X25519"
    if isinstance(key, (x448.X448PrivateKey, x448.X448PublicKey)):
        return "X448"
    return re.sub(r"^_|(Private|Public)Key$", "", type(key).__name__)  # DSA, whose module warns on import


def _is_private(key: object) -> bool:
    return hasattr(key, "private_bytes")


def _what(obj: object) -> str:
    """``a certificate``, ``an ECDSA P-256 private key``, ...: for error sentences."""
    if isinstance(obj, x509.Certificate):
        return "a certificate"
    name = f"{_key_type(obj)} {'private' if _is_private(obj) else 'public'} key"
    return f"{'an' if name[0] in 'AEIOUR' else 'a'} {name}"


def _fingerprint(public: object) -> str:
    der = public.public_bytes(serialization.Encoding.DER,  # type: ignore[attr-defined]
                              serialization.PublicFormat.SubjectPublicKeyInfo)
    return "SHA256:" + hashlib.sha256(der).hexdigest()


def _common_name(name: x509.Name) -> str:
    values = name.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(values[0].value) if values else "(none)"


def _utc(moment: dt.datetime) -> str:
    return moment.astimezone(dt.timezone.utc).isoformat().replace("+00:00", "Z")


def _describe_certificate(cert: x509.Certificate) -> list[str]:
    try:
        sans = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        alt = ", ".join([f"DNS:{n}" for n in sans.get_values_for_type(x509.DNSName)]
                        + [f"IP:{n}" for n in sans.get_values_for_type(x509.IPAddress)]) or "(none)"
    except x509.ExtensionNotFound:
        alt = "(none)"
    try:
        is_ca = cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    except x509.ExtensionNotFound:
        is_ca = False
    return [
        "certificate authority" if is_ca else "certificate",
        f"  subject CN: {_common_name(cert.subject)}",
        f"  issuer CN:  {_common_name(cert.issuer)}",
        f"  serial:     {cert.serial_number:x}",
        f"  not before: {_utc(cert.not_valid_before_utc)}",
        f"  not after:  {_utc(cert.not_valid_after_utc)}",
        f"  key:        {_key_type(cert.public_key())}",
        f"  SANs:       {alt}",
        f"  CA:         {'yes' if is_ca else 'no'}",
    ]


def describe(path: Path) -> str:
    """A few human lines saying what a PEM file holds, one paragraph per PEM block.

    A certificate: subject and issuer common names, serial, validity in UTC,
    key type, subject alternative names, whether it is a CA. A private key:
    its type and its public key's fingerprint. A public key: its type and
    fingerprint (SHA-256 of its SubjectPublicKeyInfo).
    """
    path = Path(path)
    lines = [f"{path}:"]
    for label, text in _blocks(path):
        obj = _load(path, label, text)
        if isinstance(obj, x509.Certificate):
            lines += _describe_certificate(obj)
        elif _is_private(obj):
            lines += [f"{_key_type(obj)} private key",
                      f"  public key fingerprint: {_fingerprint(obj.public_key())}"]
        else:
            lines += [f"{_key_type(obj)} public key", f"  fingerprint: {_fingerprint(obj)}"]
    return "\n".join(lines)


def load_certificate(path: Path) -> x509.Certificate:
    """The certificate in ``path`` (the first, for a chain)."""
    obj = _first(path)
    if not isinstance(obj, x509.Certificate):
        raise PkiError(f"{path} holds {_what(obj)}, not a certificate")
    return obj


def load_private_key(path: Path) -> object:
    """The (unencrypted) private key in ``path``, of any type: a TLS key such as ``vehicle.key``."""
    obj = _first(path)
    if not _is_private(obj):
        raise PkiError(f"{path} holds {_what(obj)}, not a private key")
    return obj


def certificate_hosts(path: Path) -> list[str]:
    """The host names and IP addresses a certificate is valid for (its subject alternative names)."""
    cert = load_certificate(path)
    try:
        sans = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    return [*sans.get_values_for_type(x509.DNSName), *(str(ip) for ip in sans.get_values_for_type(x509.IPAddress))]


def certificate_expiry(path: Path) -> dt.datetime:
    """When the certificate in ``path`` (the first, for a chain) stops being valid, in UTC."""
    return load_certificate(path).not_valid_after_utc


def check_key_pair(certificate: Path, key: Path) -> None:
    """Raise ``PkiError`` unless the private key in ``key`` belongs to the certificate in ``certificate``."""
    public = load_certificate(certificate).public_key()
    private = load_private_key(key)
    spki = (serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)
    if private.public_key().public_bytes(*spki) != public.public_bytes(*spki):  # type: ignore[attr-defined]
        raise PkiError(f"{key} is not the private key of the certificate {certificate}")


def check_issued_by(certificate: Path, ca: Path) -> None:
    """Raise ``PkiError`` unless the certificate in ``certificate`` was signed by the authority in ``ca``."""
    cert, authority = load_certificate(certificate), load_certificate(ca)
    try:
        is_ca = authority.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    except x509.ExtensionNotFound:
        is_ca = False
    if not is_ca:
        raise PkiError(f"{ca} is not a certificate authority (CN {_common_name(authority.subject)})")
    try:
        cert.verify_directly_issued_by(authority)
    except (ValueError, TypeError, InvalidSignature, UnsupportedAlgorithm):
        raise PkiError(f"{certificate} was not issued by the certificate authority in {ca}") from None


def load_signing_key(path: Path) -> ed25519.Ed25519PrivateKey:
    """The Ed25519 private key in ``path`` (a ``<role>.sign.key``), to sign commands with."""
    obj = _first(path)
    if not isinstance(obj, ed25519.Ed25519PrivateKey):
        raise PkiError(f"{path} holds {_what(obj)}, not an Ed25519 signing key (a <role>.sign.key file)")
    return obj


def load_verify_key(path: Path) -> ed25519.Ed25519PublicKey:
    """The Ed25519 public key in ``path`` (a ``<role>.sign.pub``), to check signed commands with."""
    obj = _first(path)
    if not isinstance(obj, ed25519.Ed25519PublicKey):
        raise PkiError(f"{path} holds {_what(obj)}, not an Ed25519 public key (a <role>.sign.pub file)")
    return obj
