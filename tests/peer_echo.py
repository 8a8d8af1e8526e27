"""A second process with its own Bus: echoes Counter messages from bench/ping to bench/pong.

Usage: python tests/peer_echo.py ENDPOINT. Prints 'ready' once subscribed; stops on n < 0.
"""

from __future__ import annotations

import asyncio
import sys

from eaauvs._bus import Bus
from eaauvs._clock import WallClock
from eaauvs._messages import Counter
from eaauvs._mission import NetworkSpec
from eaauvs._network import open_session


async def main(endpoint: str) -> None:
    session = open_session(NetworkSpec(listen=[], connect=[endpoint]))
    try:
        bus = Bus(session, WallClock(), event_key="eaauvs/t/event/bus")
        sub = bus.subscribe("eaauvs/t/bench/ping", Counter, maxlen=4096)
        print("ready", flush=True)
        async for _key, msg in sub:
            bus.publish("eaauvs/t/bench/pong", Counter(t=msg.t, n=msg.n))
            if msg.n < 0:
                break
        bus.close()
    finally:
        session.close()


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1]))
