"""``eaauvs router``: a Zenoh router for a routed deployment, as a Zenoh session in router mode.

Nodes (``eaauvs node --client --connect ENDPOINT``, or ``eaauvs run --processes --connect ENDPOINT``) and
consoles connect to it instead of to each other. It listens on the endpoints given (default: a free
loopback port, printed), with multicast scouting off, until SIGINT or SIGTERM.
"""

from __future__ import annotations

import signal
import sys
import threading

from ._mission import DEFAULT_LISTEN, NetworkSpec
from ._network import check_listening, open_bound_session

__all__ = ["run_router"]


def run_router(listen: list[str] | None, insecure: bool = False) -> int:
    """Serve until SIGINT or SIGTERM; exit code 0."""
    spec = NetworkSpec(mode="router", listen=list(listen or [DEFAULT_LISTEN]), insecure=insecure)
    check_listening(spec)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        session, endpoints = open_bound_session(spec)
        try:
            print(f"eaauvs: router listening on {', '.join(endpoints)}", file=sys.stderr, flush=True)
            stop.wait()
        finally:
            session.close()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print("eaauvs: router stopped", file=sys.stderr, flush=True)
    return 0
