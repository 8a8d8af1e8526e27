"""Opening a Zenoh session from a mission's network section, locked down.

Multicast scouting is off unless the mission turns it on, and the session
listens only on the endpoints given: by default ``tcp/127.0.0.1:0``, a free
loopback port. Port 0 in a listening endpoint means a free port, which
:func:`open_bound_session` chooses (it binds a socket to port 0 and closes it,
then has Zenoh listen there, choosing again if another process took the port
in between) and reports. With ``tls``, the
links are TLS (mutual by default: a peer without a certificate from the
mission's authority cannot join); with ``auth``, Zenoh's user-password
authentication; with either, access control by role on this session
(vehicle: everything; operator: also operator commands; viewer: subscribe
only; anyone else: nothing). Listening beyond loopback without TLS and
authentication is refused unless the mission says ``insecure: true``.
Zenoh's own error text is reduced to a sentence (its source locations are
dropped).
"""

from __future__ import annotations

import datetime as dt
import errno
import ipaddress
import json
import os
import re
import socket
from pathlib import Path
from typing import Any

import zenoh

from ._errors import EaauvsError, NetworkError
from ._mission import AccessSpec, NetworkSpec

__all__ = ["zenoh_config", "open_session", "open_bound_session", "zenoh_sentence", "check_listening",
           "insecure_endpoints", "network_problems", "endpoint_host", "access_control_config", "free_port_wanted"]

_SOURCE_LOCATION = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")


def zenoh_sentence(exc: BaseException) -> str:
    """Zenoh's error message without the Rust source locations."""
    text = _SOURCE_LOCATION.sub("", str(exc)).strip()
    return text.rstrip(".")


_ENDPOINT = re.compile(r"^[A-Za-z0-9]+/[^/\s][^\s]*$")
SECURE_PROTOCOLS = frozenset({"tls", "quic"})
NETWORK_PROTOCOLS = frozenset({"tcp", "udp", "tls", "quic", "ws"})
_ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                 "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]
_WATCH_MESSAGES = ["declare_subscriber", "query", "liveliness_token", "declare_liveliness_subscriber",
                   "liveliness_query"]


def endpoint_host(endpoint: str) -> tuple[str, str]:
    """``(protocol, host)`` of ``tcp/127.0.0.1:7447`` (metadata after ``?`` or ``#`` dropped)."""
    protocol, _, address = endpoint.partition("/")
    address = re.split(r"[?#]", address, maxsplit=1)[0]
    if address.startswith("["):
        host = address[1:address.find("]")] if "]" in address else address[1:]
    else:
        host = address.rsplit(":", 1)[0] if ":" in address else address
    return protocol.lower(), host


def _is_loopback(host: str) -> bool:
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: it may resolve anywhere


def insecure_endpoints(spec: NetworkSpec) -> list[str]:
    """The listening endpoints beyond loopback that are not both encrypted and authenticated."""
    authenticated = spec.auth is not None or (spec.tls is not None and spec.tls.mutual)
    out = []
    for endpoint in spec.listen:
        protocol, host = endpoint_host(endpoint)
        if _is_loopback(host) or protocol not in NETWORK_PROTOCOLS:
            continue  # loopback, a local socket, or a protocol Zenoh will refuse with its own sentence
        if protocol in SECURE_PROTOCOLS and spec.tls is not None and authenticated:
            continue
        out.append(endpoint)
    return out


def insecure_sentence(exposed: list[str]) -> str:
    return (f"listening on {', '.join(exposed)} reaches beyond loopback without TLS and authentication: "
            "anyone who reaches the port could join. Secure it: 'eaauvs keys init keys' makes a certificate "
            "authority and certificates; listen on tls/<address>:<port> and give network.tls "
            "{ca: keys/ca.pem, certificate: keys/vehicle.pem, key: keys/vehicle.key} (mutual TLS by default). "
            "Or, for a closed lab network only, say network.insecure: true")


def check_listening(spec: NetworkSpec, until_s: float | None = None) -> None:
    """At start, what the loader checked in the file, for the network actually used (the command line's
    ``--listen``, ``--connect`` and ``--until`` may differ): the first problem, as a sentence."""
    problems = network_problems(spec, until_s)
    if problems:
        raise NetworkError(problems[0][1])


def network_problems(spec: NetworkSpec, until_s: float | None,
                     now: dt.datetime | None = None) -> list[tuple[tuple[Any, ...], str]]:
    """What is wrong with a network section before anything starts: ``(field path, sentence)`` pairs.

    Every file it names must be readable and hold what it should (the key must match the certificate);
    a certificate must be valid now and until the mission's end (``until_s`` from now); a TLS endpoint
    needs ``tls``; listening beyond loopback needs TLS and authentication, or ``insecure: true``.
    """
    if spec.tls is not None or spec.commanders:
        from . import _pki as pki  # cryptography (0.1 s) is imported only where certificates or keys are checked

    now = now or dt.datetime.now(dt.timezone.utc)
    problems: list[tuple[tuple[Any, ...], str]] = []
    for field in ("listen", "connect"):
        for i, endpoint in enumerate(getattr(spec, field)):
            if not _ENDPOINT.match(endpoint):
                problems.append(((field, i), f"{endpoint!r} is not a Zenoh endpoint: expected <protocol>/<address>, "
                                             "e.g. tcp/127.0.0.1:7447 or tls/192.168.1.20:7447"))
            elif endpoint_host(endpoint)[0] in SECURE_PROTOCOLS and spec.tls is None:
                problems.append(((field, i), f"{endpoint} is a TLS endpoint but the network section has no 'tls' "
                                             "(give ca, certificate and key)"))
    exposed = insecure_endpoints(spec)
    if exposed and not spec.insecure:
        problems.append((("listen",), insecure_sentence(exposed)))
    if spec.tls is not None:
        tls = spec.tls
        loaded: set[str] = set()
        for field, loader in (("ca", pki.load_certificate), ("certificate", pki.load_certificate),
                              ("key", pki.load_private_key)):
            path = getattr(tls, field)
            try:
                loader(path)
                loaded.add(field)
            except EaauvsError as exc:
                problems.append((("tls", field), str(exc)))
        # the pair and the issuer only between files that loaded (a broken file is said once, at its own field)
        if {"certificate", "key"} <= loaded:
            try:
                pki.check_key_pair(tls.certificate, tls.key)
            except EaauvsError as exc:
                problems.append((("tls", "key"), str(exc)))
        if {"ca", "certificate"} <= loaded:
            try:
                pki.check_issued_by(tls.certificate, tls.ca)
            except EaauvsError as exc:
                problems.append((("tls", "certificate"), str(exc)))
        for field in ("ca", "certificate"):
            try:
                expiry = pki.certificate_expiry(getattr(tls, field))
            except EaauvsError:
                continue
            if expiry <= now:
                problems.append((("tls", field), f"{getattr(tls, field)} expired on {expiry:%Y-%m-%d %H:%M} UTC; "
                                                 "make new keys with 'eaauvs keys init'"))
            elif until_s is not None and expiry <= now + dt.timedelta(seconds=until_s):
                problems.append((("tls", field), f"{getattr(tls, field)} expires on {expiry:%Y-%m-%d %H:%M} UTC, "
                                                 f"before the mission's end ({until_s:g} s from now); make new keys "
                                                 "with 'eaauvs keys init' or shorten clock.until"))
    if spec.tls is not None:
        try:
            hosts = pki.certificate_hosts(spec.tls.certificate)
        except EaauvsError:
            hosts = None  # reported above
        for i, endpoint in enumerate(spec.listen):
            protocol, host = endpoint_host(endpoint)
            if hosts is None or protocol not in SECURE_PROTOCOLS or host in ("0.0.0.0", "::", "") or host in hosts:
                continue
            problems.append((("listen", i), f"{endpoint}: {spec.tls.certificate} is valid for "
                             f"{', '.join(hosts) or 'no host'}, not {host}, so peers would refuse it; make the "
                             f"vehicle's certificate with 'eaauvs keys init DIR --host {host}'"))
    if spec.auth is not None:
        for field in ("password_file", "dictionary"):
            path = getattr(spec.auth, field)
            if path is not None:
                try:
                    text = Path(path).read_text(encoding="utf-8")
                except (OSError, UnicodeDecodeError) as exc:
                    problems.append((("auth", field), f"cannot read {path}: {getattr(exc, 'strerror', None) or exc}"))
                    continue
                if field == "dictionary" and not any(":" in line for line in text.splitlines()):
                    problems.append((("auth", field), f"{path} holds no 'user:password' line"))
                if field == "password_file" and not text.strip():
                    problems.append((("auth", field), f"{path} is empty; expected the password on one line"))
    for i, commander in enumerate(spec.commanders):
        try:
            pki.load_verify_key(commander.public_key)
        except EaauvsError as exc:
            problems.append((("commanders", i, "public_key"), str(exc)))
    names = [c.name for c in spec.commanders]
    for i, name in enumerate(names):
        if name in names[:i]:
            problems.append((("commanders", i, "name"), f"a second commander named {name!r}"))
    return problems


def access_control_config(access: AccessSpec) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for the roles: deny by default, then per role what it may do."""
    rules = [
        {"id": "vehicle-all", "messages": _ALL_MESSAGES, "flows": ["ingress", "egress"], "permission": "allow",
         "key_exprs": ["eaauvs/**", "@/**"]},
        {"id": "watch", "messages": _WATCH_MESSAGES, "flows": ["ingress"], "permission": "allow",
         "key_exprs": ["eaauvs/**", "@/**"]},
        {"id": "receive", "messages": ["put", "delete", "reply", "liveliness_token"], "flows": ["egress"],
         "permission": "allow", "key_exprs": ["eaauvs/**", "@/**"]},
        {"id": "command", "messages": ["put"], "flows": ["ingress"], "permission": "allow",
         "key_exprs": ["eaauvs/*/operator/**"]},
        # in peer mode an operator sends its command only once it has learnt of the vehicle's subscriber
        {"id": "announce", "messages": ["declare_subscriber"], "flows": ["egress"], "permission": "allow",
         "key_exprs": ["eaauvs/*/operator/**"]},
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    grants = {"vehicle": ["vehicle-all"], "operator": ["watch", "receive", "command", "announce"],
              "viewer": ["watch", "receive"]}
    for role, rule_ids in grants.items():
        names = getattr(access, role)
        if not names:
            continue
        ids = []
        for kind in ("cert_common_names", "usernames"):
            sid = f"{role}-{kind}"
            subjects.append({"id": sid, kind: list(names)})
            ids.append(sid)
        policies.append({"rules": rule_ids, "subjects": ids})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


GUARDED_INGRESS_HZ = 10.0


def guard_downsampling(spec: NetworkSpec, roots: list[str]) -> list[dict[str, Any]]:
    """Zenoh's ingress downsampling for the vehicles whose processes this session serves.

    Remote puts on the categories a vehicle keeps for itself are refused by the bus anyway; capping them
    in Zenoh's transport (at 10 a second per category) keeps a flood of them from ever reaching Python,
    so the loops keep their rate; the bus still sees enough of them to report the attempt. Operator
    commands are not capped here: Zenoh's downsampling keeps a minimum interval per rule, which would drop
    two legitimate commands sent within it without a word; the bus's per-origin token bucket limits them
    instead. Keys the mission declares other processes publish (``accept_remote``) are not capped.
    """
    from ._keys import CATEGORIES, REMOTE_WRITABLE_CATEGORIES

    declared = {pattern.split("/", 1)[0] for pattern in spec.accept_remote}
    if any("*" in d for d in declared):
        return []  # the mission takes remote writes across categories: nothing to cap
    rules = []
    for root in roots:
        for category in sorted(CATEGORIES - REMOTE_WRITABLE_CATEGORIES - declared):
            rules.append({"key_expr": f"{root}/{category}/**", "freq": GUARDED_INGRESS_HZ})
    return [{"id": "eaauvs-guard", "flows": ["ingress"], "messages": ["put", "delete"], "rules": rules}] if rules else []


def zenoh_config(spec: NetworkSpec, guarded_roots: list[str] | tuple[str, ...] = ()) -> zenoh.Config:
    for endpoint in (*spec.listen, *spec.connect):
        if not _ENDPOINT.match(endpoint):
            raise NetworkError(f"{endpoint!r} is not a Zenoh endpoint: expected <protocol>/<address>, "
                               f"e.g. tcp/127.0.0.1:7447")
    cfg = zenoh.Config()
    try:
        cfg.insert_json5("mode", json.dumps(spec.mode))
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(spec.multicast_scouting))
        cfg.insert_json5("scouting/gossip/enabled", json.dumps(bool(spec.connect) or spec.mode != "peer"))
        cfg.insert_json5("listen/endpoints", json.dumps(spec.listen))
        cfg.insert_json5("connect/endpoints", json.dumps(spec.connect))
        cfg.insert_json5("scouting/delay", "0")  # with explicit endpoints, open() need not wait for scouting
        # Shared memory between sessions on one host bypasses the transport's size limit: off, so that the
        # limit holds for every peer.
        cfg.insert_json5("transport/shared_memory/enabled", "false")
        # the transport refuses anything larger than the largest payload any category allows
        largest = max(spec.limits.payload_bytes, spec.limits.camera_bytes) + 64 * 1024
        cfg.insert_json5("transport/link/rx/max_message_size", json.dumps(largest))
        for key, value in _security_entries(spec):
            cfg.insert_json5(key, json.dumps(value))
        if guarded_roots:
            cfg.insert_json5("downsampling", json.dumps(guard_downsampling(spec, list(guarded_roots))))
    except zenoh.ZError as exc:
        raise NetworkError(f"the network section is not a valid Zenoh configuration: {zenoh_sentence(exc)}") from None
    return cfg


def _security_entries(spec: NetworkSpec) -> list[tuple[str, Any]]:
    entries: list[tuple[str, Any]] = []
    if spec.tls is not None:
        tls = spec.tls
        base = "transport/link/tls"
        entries += [
            (f"{base}/root_ca_certificate", str(tls.ca)),
            (f"{base}/listen_certificate", str(tls.certificate)),
            (f"{base}/listen_private_key", str(tls.key)),
            (f"{base}/connect_certificate", str(tls.certificate)),
            (f"{base}/connect_private_key", str(tls.key)),
            (f"{base}/enable_mtls", tls.mutual),
            (f"{base}/verify_name_on_connect", True),
            (f"{base}/close_link_on_expiration", True),
        ]
    if spec.auth is not None:
        auth = spec.auth
        if auth.user is not None and auth.password_file is not None:
            entries += [("transport/auth/usrpwd/user", auth.user),
                        ("transport/auth/usrpwd/password", Path(auth.password_file).read_text(encoding="utf-8").strip())]
        if auth.dictionary is not None:
            entries.append(("transport/auth/usrpwd/dictionary_file", str(auth.dictionary)))
    access = spec.access_control
    if access is not None:
        entries.append(("access_control", access_control_config(access)))
    return entries


def open_session(spec: NetworkSpec, guarded_roots: list[str] | tuple[str, ...] = ()) -> zenoh.Session:
    """A session for ``spec``; ``guarded_roots``: the vehicles (``eaauvs/<name>``) whose processes it serves,
    whose own keys the transport then guards (:func:`guard_downsampling`)."""
    return open_bound_session(spec, guarded_roots)[0]


_SOCKET_TYPES = {"tcp": socket.SOCK_STREAM, "tls": socket.SOCK_STREAM, "ws": socket.SOCK_STREAM,
                 "udp": socket.SOCK_DGRAM, "quic": socket.SOCK_DGRAM}
FREE_PORT_ATTEMPTS = 5
_IN_USE = os.strerror(errno.EADDRINUSE)  # "Address already in use", as Zenoh quotes the system's error


def _split_metadata(endpoint: str) -> tuple[str, str]:
    """``("tcp/127.0.0.1:0", "?iface=lo")`` from ``tcp/127.0.0.1:0?iface=lo``."""
    found = re.search(r"[?#]", endpoint)
    return (endpoint[:found.start()], endpoint[found.start():]) if found else (endpoint, "")


def free_port_wanted(endpoint: str) -> bool:
    """Whether a listening endpoint asks for a free port: port 0 on a TCP or UDP based protocol."""
    address, _ = _split_metadata(endpoint)
    return address.partition("/")[0].lower() in _SOCKET_TYPES and address.endswith(":0")


def _with_free_port(endpoint: str) -> str:
    """``endpoint`` with its port 0 replaced by a port that is free on its host now."""
    address, metadata = _split_metadata(endpoint)
    protocol, host = endpoint_host(endpoint)
    kind = _SOCKET_TYPES[protocol]
    try:
        family, _, _, _, sockaddr = socket.getaddrinfo(host or None, 0, type=kind, flags=socket.AI_PASSIVE)[0]
        with socket.socket(family, kind) as probe:
            probe.bind(sockaddr)
            port = probe.getsockname()[1]
    except OSError as exc:
        raise NetworkError(f"cannot find a free port to listen on {endpoint}: {exc.strerror or exc}") from None
    return f"{address[:-1]}{port}{metadata}"


def _in_use(exc: zenoh.ZError, listen: list[str]) -> str | None:
    """The endpoint of ``listen`` that Zenoh could not listen on because the address is taken, if that is the
    error ("" when the error does not say which)."""
    text = str(exc)
    if _IN_USE not in text:
        return None
    for endpoint in listen:
        address = _split_metadata(endpoint)[0].partition("/")[2]
        if re.search(re.escape(address) + r"(?!\d)", text):
            return endpoint
    return ""


def open_bound_session(spec: NetworkSpec,
                       guarded_roots: list[str] | tuple[str, ...] = ()) -> tuple[zenoh.Session, list[str]]:
    """A session for ``spec`` and the endpoints it listens on, each port 0 replaced by the free port chosen.

    A named port that is taken is a :class:`~eaauvs._errors.NetworkError` saying so; a chosen one that another
    process took before Zenoh listened is chosen again (up to :data:`FREE_PORT_ATTEMPTS` times).
    """
    wanted = [free_port_wanted(endpoint) for endpoint in spec.listen]
    for attempt in range(FREE_PORT_ATTEMPTS):
        listen = [_with_free_port(ep) if free else ep for ep, free in zip(spec.listen, wanted)]
        actual = spec.model_copy(update={"listen": listen})
        try:
            return zenoh.open(zenoh_config(actual, guarded_roots)), listen
        except zenoh.ZError as exc:
            busy = _in_use(exc, listen)
            chosen = busy is not None and any(wanted) and (busy == "" or wanted[listen.index(busy)])
            if chosen and attempt + 1 < FREE_PORT_ATTEMPTS:
                continue
            if busy:
                raise NetworkError(f"cannot listen on {busy}: the address is already in use (another mission "
                                   "or program listens there); name a free port with --listen or "
                                   "network.listen, or port 0 for any free one") from None
            where = ", ".join([*(f"listen {ep}" for ep in listen), *(f"connect {ep}" for ep in spec.connect)])
            raise NetworkError(f"cannot open the Zenoh session ({where or 'no endpoint'}): "
                               f"{zenoh_sentence(exc)}") from None
    raise AssertionError("unreachable")  # pragma: no cover
