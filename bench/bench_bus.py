"""Benchmark of the bus: in-process latency and throughput, cross-process latency.

Goals: in-process delivery (``Bus.publish`` call to the receiving task's
wake-up) under 20 us median; the bus adds at most 30 % to raw Zenoh's
cross-process round trip.

In-process figures run in one asyncio loop on one pinned core, with a Bus
built as the runtime builds it (a real Zenoh session, the wall clock).

Cross-process figures: this process (pinned to core 0) starts a peer (this
script with ``--peer``, pinned to core 1) that echoes pings as pongs, over TCP
on 127.0.0.1. Three variants run interleaved, in blocks, in the same run:

- raw: zenoh-python only, 64-byte payload, the waiter blocks in ``recv()``
  and the peer echoes from the subscriber callback (the ``z_ping`` pattern);
- raw+asyncio: the same Zenoh traffic, but the waiter is an asyncio task woken
  through ``call_soon_threadsafe``, as any asyncio program must be (shows how
  much of the bus's cost is the loop wake-up itself);
- bus: both sides use ``eaauvs._bus.Bus`` and ``Counter`` messages; the peer is
  an asyncio task that awaits its subscription and publishes a new Counter.

Usage::

    python bench/bench_bus.py [--quick] [--inprocess] [--json FILE]
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import (  # noqa: E402
    free_port, latency_summary_us, machine, median, pin, table, wait_until, write_json, zenoh_config,
)

import zenoh  # noqa: E402

from eaauvs._bus import Bus  # noqa: E402
from eaauvs._clock import WallClock  # noqa: E402
from eaauvs._messages import Counter  # noqa: E402

EVENT_KEY = "eaauvs/b/event/bus"
RAW_PING, RAW_PONG = "bench/raw/ping", "bench/raw/pong"
ARAW_PING, ARAW_PONG = "bench/araw/ping", "bench/araw/pong"
AARAW_PING, AARAW_PONG = "bench/aaraw/ping", "bench/aaraw/pong"
BUS_PING, BUS_PONG = "eaauvs/b/bench/ping", "eaauvs/b/bench/pong"
PAYLOAD = bytes(range(64))


# -- in-process ----------------------------------------------------------------


async def inproc_latency(bus: Bus, n: int, warmup: int) -> list[int]:
    """publish() call to the wake-up of the task awaiting ``sub.get()``, one message at a time."""
    sub = bus.subscribe("eaauvs/b/bench/lat", Counter, owner="rx", maxlen=16)
    total = n + warmup
    t_pub = [0] * total
    lat: list[int] = []
    ack = asyncio.Event()
    perf = time.perf_counter_ns

    async def receiver() -> None:
        for _ in range(total):
            _, msg = await sub.get()
            t1 = perf()
            lat.append(t1 - t_pub[msg.n])
            ack.set()

    rx = asyncio.create_task(receiver())
    await asyncio.sleep(0)  # let the receiver reach its first get()
    for i in range(total):
        msg = Counter(t=time.time(), n=i)
        ack.clear()
        t_pub[i] = perf()  # the timestamp is taken just before publish, the message already built
        bus.publish("eaauvs/b/bench/lat", msg)
        await ack.wait()
    await rx
    sub.close()
    return lat[warmup:]


async def inproc_throughput(bus: Bus, total: int, burst: int, construct: bool) -> float:
    """Messages per second: one task publishes bursts, another drains them."""
    key = f"eaauvs/b/bench/tp{int(construct)}"
    sub = bus.subscribe(key, Counter, owner="rx", maxlen=burst)
    prebuilt = [Counter(t=0.5, n=i) for i in range(burst)]
    ack = asyncio.Event()
    got = 0

    async def receiver() -> None:
        nonlocal got
        while True:
            await sub.get()
            got += 1 + len(sub.drain())
            if got >= burst:
                got = 0
                ack.set()

    rx = asyncio.create_task(receiver())
    await asyncio.sleep(0)
    publish = bus.publish
    rounds = max(1, total // burst)
    t0 = time.perf_counter()
    for _ in range(rounds):
        ack.clear()
        if construct:
            for i in range(burst):
                publish(key, Counter(t=0.5, n=i))
        else:
            for m in prebuilt:
                publish(key, m)
        await ack.wait()
    dt = time.perf_counter() - t0
    rx.cancel()
    try:
        await rx
    except asyncio.CancelledError:
        pass
    sub.close()
    assert sub.dropped == 0, "the throughput mailbox dropped messages"
    return rounds * burst / dt


def publish_cost_ns(bus: Bus, total: int) -> float:
    """ns per publish() of a prebuilt message to three local subscriptions (latest-only, a callback, a mailbox
    emptied between bursts), no task switch: the delivery itself, as a plant's commands and the agents' reads
    take it."""
    key = "eaauvs/b/bench/fan"
    seen = []
    subs = [bus.subscribe(key, Counter, owner="latest", latest_only=True),
            bus.subscribe(key, Counter, owner="callback", callback=lambda k, m: seen.append(m)),
            bus.subscribe(key, Counter, owner="mailbox", maxlen=256)]
    msgs = [Counter(t=0.5, n=i) for i in range(256)]
    publish = bus.publish
    perf = time.perf_counter_ns
    elapsed = 0
    for _ in range(max(1, total // len(msgs))):
        t0 = perf()
        for m in msgs:
            publish(key, m)
        elapsed += perf() - t0
        seen.clear()
        subs[2].drain()
    for sub in subs:
        sub.close()
    return elapsed / (max(1, total // len(msgs)) * len(msgs))


def construct_rate(total: int) -> float:
    """Counter constructions (pydantic validation) per second, for comparison."""
    t0 = time.perf_counter()
    for i in range(total):
        Counter(t=0.5, n=i)
    return total / (time.perf_counter() - t0)


async def run_inproc(quick: bool) -> dict:
    session = zenoh.open(zenoh_config(listen=[f"tcp/127.0.0.1:{free_port()}"]))
    try:
        bus = Bus(session, WallClock(), event_key=EVENT_KEY)
        try:
            reps = 3 if quick else 7
            n_lat = 2000 if quick else 5000
            tp_total = 20_000 if quick else 100_000
            burst = 256
            lat: list[int] = []
            tp_pre: list[float] = []
            tp_con: list[float] = []
            con: list[float] = []
            fan: list[float] = []
            await inproc_latency(bus, 500, 100)  # warm-up of every path
            for _ in range(reps):  # interleaved repetitions
                lat += await inproc_latency(bus, n_lat // reps + 1, 100)
                fan.append(publish_cost_ns(bus, tp_total // reps))
                tp_pre.append(await inproc_throughput(bus, tp_total // reps, burst, construct=False))
                tp_con.append(await inproc_throughput(bus, tp_total // reps, burst, construct=True))
                con.append(construct_rate(tp_total // reps))
            return {
                "latency": latency_summary_us(lat),
                "throughput_prebuilt_msg_s": median(tp_pre),
                "throughput_construct_msg_s": median(tp_con),
                "construct_only_msg_s": median(con),
                "publish_three_local_ns": median(fan),
                "burst": burst,
                "repetitions": reps,
                "stats": {"published": bus.stats.published, "delivered": bus.stats.delivered,
                          "remote_sent": bus.stats.remote_sent},
            }
        finally:
            bus.close()
    finally:
        session.close()


# -- cross-process: the echoing peer --------------------------------------------


def peer_main(connect: str, core: int | None) -> None:
    pin(core)
    session = zenoh.open(zenoh_config(connect=[connect]))
    try:
        asyncio.run(_peer(session))
    finally:
        session.close()


async def _peer(session: zenoh.Session) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    raw_pong = session.declare_publisher(RAW_PONG)
    araw_pong = session.declare_publisher(ARAW_PONG)
    aaraw_pong = session.declare_publisher(AARAW_PONG)

    def on_aaraw(sample: zenoh.Sample) -> None:  # Zenoh thread -> the loop -> put from the loop
        loop.call_soon_threadsafe(aaraw_pong.put, sample.payload.to_bytes())

    subs = [
        session.declare_subscriber(RAW_PING, lambda s: raw_pong.put(s.payload)),
        session.declare_subscriber(ARAW_PING, lambda s: araw_pong.put(s.payload)),
        session.declare_subscriber(AARAW_PING, on_aaraw),
    ]
    bus = Bus(session, WallClock(), event_key="eaauvs/c/event/bus")
    bsub = bus.subscribe(BUS_PING, Counter, owner="echo", maxlen=64)
    probe = session.declare_publisher(BUS_PONG)  # only to see that the parent listens on pong

    async def echo() -> None:
        async for _, msg in bsub:
            bus.publish(BUS_PONG, Counter(t=msg.t, n=msg.n))

    def on_stdin() -> None:  # the parent closes our stdin to stop us
        if not os.read(sys.stdin.fileno(), 4096):
            stop.set()

    try:
        for pub in (raw_pong, araw_pong, aaraw_pong, probe):
            wait_until(lambda: pub.matching_status.matching, 10.0, "the parent's pong subscribers")
        probe.undeclare()
        task = asyncio.create_task(echo())
        loop.add_reader(sys.stdin.fileno(), on_stdin)
        print("ready", flush=True)
        await stop.wait()
        loop.remove_reader(sys.stdin.fileno())
        task.cancel()
        try:
            await task
        except asyncio.CancelledError:
            pass
    finally:
        bus.close()
        for s in subs:
            s.undeclare()
        for pub in (raw_pong, araw_pong, aaraw_pong):
            pub.undeclare()


# -- cross-process: the timing side ------------------------------------------------


def raw_block(pub: zenoh.Publisher, sub: zenoh.Subscriber, n: int) -> list[int]:
    perf = time.perf_counter_ns
    out = []
    for _ in range(n):
        t0 = perf()
        pub.put(PAYLOAD)
        sub.recv()
        out.append(perf() - t0)
    return out


class AsyncRaw:
    """Raw zenoh traffic; the waiter is an asyncio task woken from Zenoh's thread."""

    def __init__(self, session: zenoh.Session, ping: str, pong: str) -> None:
        self.loop = asyncio.get_running_loop()
        self.pub = session.declare_publisher(ping)
        self.fut: asyncio.Future | None = None
        self.sub = session.declare_subscriber(pong, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        self.loop.call_soon_threadsafe(self._wake, data)

    def _wake(self, data: bytes) -> None:
        fut = self.fut
        if fut is not None and not fut.done():
            fut.set_result(data)

    async def block(self, n: int) -> list[int]:
        perf = time.perf_counter_ns
        loop = self.loop
        out = []
        for _ in range(n):
            self.fut = loop.create_future()
            t0 = perf()
            self.pub.put(PAYLOAD)
            await self.fut
            out.append(perf() - t0)
        return out

    def close(self) -> None:
        self.sub.undeclare()
        self.pub.undeclare()


async def bus_block(bus: Bus, sub, n: int, base: int) -> list[int]:
    perf = time.perf_counter_ns
    out = []
    for i in range(n):
        msg = Counter(t=time.time(), n=base + i)
        t0 = perf()
        bus.publish(BUS_PING, msg)
        _, pong = await sub.get()
        out.append(perf() - t0)
        if pong.n != base + i:
            raise RuntimeError(f"pong {pong.n} for ping {base + i}: a message was lost or reordered")
    return out


async def _bus_handshake(bus: Bus, sub, timeout: float = 10.0) -> None:
    """Until one ping comes back: both sides' publishers then match (bounded wait)."""
    deadline = time.monotonic() + timeout
    n = -1
    while True:
        bus.publish(BUS_PING, Counter(t=0.0, n=n))
        try:
            _, pong = await asyncio.wait_for(sub.get(), 0.2)
            if pong.n == n:
                sub.drain()
                return
        except asyncio.TimeoutError:
            pass
        if time.monotonic() > deadline:
            raise TimeoutError("the peer's bus never answered")
        n -= 1


VARIANTS = ("raw", "raw_asyncio", "raw_asyncio_both", "bus")


async def run_cross(quick: bool, session: zenoh.Session, child: subprocess.Popen) -> dict:
    raw_pub = session.declare_publisher(RAW_PING)
    raw_sub = session.declare_subscriber(RAW_PONG)  # FIFO channel, blocking recv()
    araw = AsyncRaw(session, ARAW_PING, ARAW_PONG)
    aaraw = AsyncRaw(session, AARAW_PING, AARAW_PONG)
    bus = Bus(session, WallClock(), event_key=EVENT_KEY)
    bsub = bus.subscribe(BUS_PONG, Counter, owner="pinger", maxlen=64)
    try:
        child_ready = await asyncio.to_thread(child.stdout.readline)
        if child_ready.strip() != "ready":
            raise RuntimeError(f"the peer did not start (said {child_ready!r})")
        wait_until(lambda: all(p.matching_status.matching for p in (raw_pub, araw.pub, aaraw.pub)),
                   10.0, "the peer's raw subscribers")
        await _bus_handshake(bus, bsub)
        block = 200 if quick else 500
        rounds = 4 if quick else 12
        base = 2_000_000

        async def one(name: str, n: int) -> list[int]:
            nonlocal base
            if name == "raw":
                return raw_block(raw_pub, raw_sub, n)
            if name == "raw_asyncio":
                return await araw.block(n)
            if name == "raw_asyncio_both":
                return await aaraw.block(n)
            base += n
            return await bus_block(bus, bsub, n, base - n)

        for name in VARIANTS:  # warm-up
            await one(name, 200)
        samples: dict[str, list[int]] = {k: [] for k in VARIANTS}
        per_round: dict[str, list[float]] = {k: [] for k in VARIANTS}
        order = list(VARIANTS)
        for r in range(rounds):
            k = r % len(order)
            for name in order[k:] + order[:k]:  # rotate the order each round
                s = await one(name, block)
                samples[name] += s
                per_round[name].append(median(s))
        out: dict = {k: latency_summary_us(v) for k, v in samples.items()}
        out["ratio_bus_raw_of_medians"] = out["bus"]["median_us"] / out["raw"]["median_us"]
        out["ratio_bus_raw_per_round"] = [b / r for b, r in zip(per_round["bus"], per_round["raw"])]
        out["ratio_bus_raw_asyncio_both_of_medians"] = (
            out["bus"]["median_us"] / out["raw_asyncio_both"]["median_us"])
        out["block"] = block
        out["rounds"] = rounds
        out["bus_payload_bytes"] = len(Counter(t=time.time(), n=base).model_dump_json())
        out["raw_payload_bytes"] = len(PAYLOAD)
        return out
    finally:
        bus.close()
        araw.close()
        aaraw.close()
        raw_sub.undeclare()
        raw_pub.undeclare()


async def cross_main(quick: bool) -> dict:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    session = zenoh.open(zenoh_config(listen=[endpoint]))
    child = None
    try:
        child = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--peer", endpoint, "--core", "1"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )
        return await run_cross(quick, session, child)
    finally:
        if child is not None:
            child.stdin.close()  # the peer stops on EOF
            try:
                child.wait(10)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
        session.close()


# -- report -------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short run")
    ap.add_argument("--json", metavar="FILE", help="write the figures to FILE")
    ap.add_argument("--inprocess", action="store_true", help="the in-process figures only")
    ap.add_argument("--peer", metavar="ENDPOINT", help=argparse.SUPPRESS)
    ap.add_argument("--core", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.peer:
        peer_main(args.peer, args.core)
        return
    core = pin(args.core)
    gc.collect()
    inproc = asyncio.run(run_inproc(args.quick))
    if args.inprocess:
        import eaauvs

        print(f"in-process only ({'quick' if args.quick else 'full'}), eaauvs from {Path(eaauvs.__file__).parent}")
        print(f"publish() -> receiver wake-up: {inproc['latency']['median_us']:.2f} us median")
        print(f"publish() to three local subscriptions: {inproc['publish_three_local_ns']:.0f} ns")
        print(f"throughput, prebuilt: {inproc['throughput_prebuilt_msg_s']:.0f} msg/s")
        write_json(args.json, {"benchmark": "bus", "quick": args.quick, "machine": machine(), "core": core,
                               "inprocess": inproc})
        return
    cross = asyncio.run(cross_main(args.quick))

    lat = inproc["latency"]
    print(f"bus benchmark ({'quick' if args.quick else 'full'}), this process on core {core}, peer on core 1\n")
    print("In-process (one asyncio loop, Bus over a real session, wall clock)")
    print(table(["figure", "median", "p99", "goal"], [
        ["publish() -> receiver wake-up (us)", lat["median_us"], lat["p99_us"], "< 20 us median"],
    ]))
    print()
    print(table(["throughput (msg/s, burst of %d)" % inproc["burst"], "median"], [
        ["publish only (prebuilt message)", inproc["throughput_prebuilt_msg_s"]],
        ["construct (pydantic) + publish", inproc["throughput_construct_msg_s"]],
        ["construct only, no bus", inproc["construct_only_msg_s"]],
    ]))
    print(f"publish() of a prebuilt message to three local subscriptions, no task switch: "
          f"{inproc['publish_three_local_ns']:.0f} ns")
    print()
    print(f"Cross-process round trip over tcp/127.0.0.1 ({cross['rounds']} interleaved rounds"
          f" of {cross['block']} per variant)")
    print(table(["variant", "median (us)", "p99 (us)", "min (us)"], [
        ["raw zenoh (blocking recv)", cross["raw"]["median_us"], cross["raw"]["p99_us"], cross["raw"]["min_us"]],
        ["raw zenoh, asyncio waiter", cross["raw_asyncio"]["median_us"], cross["raw_asyncio"]["p99_us"],
         cross["raw_asyncio"]["min_us"]],
        ["raw zenoh, asyncio on both sides", cross["raw_asyncio_both"]["median_us"],
         cross["raw_asyncio_both"]["p99_us"], cross["raw_asyncio_both"]["min_us"]],
        ["eaauvs bus (Counter)", cross["bus"]["median_us"], cross["bus"]["p99_us"], cross["bus"]["min_us"]],
    ]))
    rr = cross["ratio_bus_raw_per_round"]
    print(f"\nbus / raw (medians): {cross['ratio_bus_raw_of_medians']:.2f}  (goal <= 1.30;"
          f" per round: {min(rr):.2f}..{max(rr):.2f})")
    print(f"bus / raw with asyncio on both sides (medians): {cross['ratio_bus_raw_asyncio_both_of_medians']:.2f}")
    write_json(args.json, {"benchmark": "bus", "quick": args.quick, "machine": machine(), "core": core,
                           "inprocess": inproc, "crossprocess": cross})


if __name__ == "__main__":
    main()
