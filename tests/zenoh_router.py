"""A Zenoh router for the console's routed tests: ``python tests/zenoh_router.py ENDPOINT``.

A Zenoh session in router mode listening on ENDPOINT (multicast scouting off); it prints ``router on
ENDPOINT`` on standard error once open, and closes on SIGTERM or when its standard input closes.
"""

from __future__ import annotations

import signal
import sys
import threading

from eaauvs._mission import NetworkSpec
from eaauvs._network import zenoh_config

import zenoh


def main(endpoint: str) -> None:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with zenoh.open(zenoh_config(NetworkSpec(mode="router", listen=[endpoint]))):
        print(f"router on {endpoint}", file=sys.stderr, flush=True)
        stop.wait()


if __name__ == "__main__":
    main(sys.argv[1])
