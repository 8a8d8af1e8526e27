"""Benchmark of the runtime's overhead on the simulated clock.

Goal: 10 agents at 50 Hz on a null plant (the ``idle`` vehicle), simulated
clock, each step publishing one ``Counter`` that another agent receives, run
at least 250 times faster than real time on one core, with the framework's
full message path.

Rows, measured interleaved in the same run (round-robin, one of each per
repetition), on one pinned core (Zenoh's threads included):

- prototype, no messages: 10 bare asyncio tasks on a minimal virtual clock
  (a heap of wake times and futures, no framework);
- prototype, one message per step: the same, each step constructs one
  validated ``Counter`` and appends it to another task's deque, and drains its
  own deque;
- framework, no messages: ``Runtime`` with 10 ``counter`` agents that neither
  publish nor receive (the scheduler, supervisor and health alone);
- framework: 10 ``counter`` agents a0..a9, ``publish: c{i}``, ``receive:
  c{(i+1)%10}`` (the goal's configuration);
- framework + recording: the same, recording every message to MCAP.

``MissionResult.real_time_factor`` (simulated time over the wall time of
``Runtime.run``, Zenoh session open and close included) is the framework's
figure.

Usage::

    python bench/bench_runtime.py [--quick] [--json FILE]
"""

from __future__ import annotations

import asyncio
import gc
import heapq
import itertools
import sys
import tempfile
import time
from collections import deque
from pathlib import Path
from typing import Any, Callable

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, free_port, machine, median, pin, table, write_json  # noqa: E402

from eaauvs._messages import Counter  # noqa: E402
from eaauvs._mission import Mission  # noqa: E402
from eaauvs._registry import Registry  # noqa: E402
from eaauvs._runtime import Runtime  # noqa: E402

N_AGENTS = 10
RATE_HZ = 50.0
GOAL_RTF = 250.0


# -- the bare prototype ---------------------------------------------------------


class ProtoClock:
    """A minimal virtual clock: advance to the earliest wake-up once every task waits."""

    def __init__(self, n_tasks: int) -> None:
        self.now_ns = 0
        self.heap: list[tuple[int, int, asyncio.Future[None]]] = []
        self.seq = itertools.count()
        self.busy = n_tasks
        self.idle = asyncio.Event()

    async def sleep_until(self, t_ns: int) -> None:
        fut = asyncio.get_running_loop().create_future()
        heapq.heappush(self.heap, (t_ns, next(self.seq), fut))
        self.busy -= 1
        if self.busy == 0:
            self.idle.set()
        await fut

    async def drive(self, until_ns: int) -> None:
        heap = self.heap
        while True:
            while self.busy:
                self.idle.clear()
                await self.idle.wait()
            if not heap or heap[0][0] > until_ns:
                return
            t = heap[0][0]
            self.now_ns = t
            while heap and heap[0][0] == t:
                fut = heapq.heappop(heap)[2]
                self.busy += 1
                fut.set_result(None)


async def _proto_task(i: int, clock: ProtoClock, period_ns: int, boxes: list[deque] | None,
                      received: list[int]) -> None:
    k = 0
    while True:
        await clock.sleep_until(k * period_ns)
        if boxes is not None:
            boxes[(i - 1) % N_AGENTS].append(Counter(t=clock.now_ns / 1e9, n=k))
            box = boxes[i]
            received[i] += len(box)
            box.clear()
        k += 1


async def _proto(until: float, messages: bool) -> tuple[float, int]:
    clock = ProtoClock(N_AGENTS)
    period_ns = int(round(1e9 / RATE_HZ))
    boxes = [deque() for _ in range(N_AGENTS)] if messages else None
    received = [0] * N_AGENTS
    t0 = time.perf_counter()
    tasks = [asyncio.create_task(_proto_task(i, clock, period_ns, boxes, received)) for i in range(N_AGENTS)]
    await clock.drive(int(round(until * 1e9)))
    wall = time.perf_counter() - t0
    for t in tasks:
        t.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    return until / wall, sum(received)


def run_proto(until: float, messages: bool) -> dict[str, Any]:
    rtf, received = asyncio.run(_proto(until, messages))
    return {"rtf": rtf, "received": received}


# -- the framework ----------------------------------------------------------------


def mission(until: float, messages: bool) -> Mission:
    agents = []
    for i in range(N_AGENTS):
        params = {"publish": f"c{i}", "receive": f"c{(i + 1) % N_AGENTS}"} if messages else {}
        agents.append({"type": "counter", "name": f"a{i}", "rate_hz": RATE_HZ, "params": params})
    return Mission.model_validate({
        "name": "bench-runtime",
        "vehicle": {"type": "idle"},
        "clock": {"mode": "simulated", "until": until},
        "agents": agents,
        "network": {"mode": "peer", "listen": [f"tcp/127.0.0.1:{free_port()}"], "connect": []},
    })


def run_framework(registry: Registry, until: float, messages: bool, record_dir: Path | None) -> dict[str, Any]:
    record = record_dir / f"run-{time.monotonic_ns()}.mcap" if record_dir is not None else None
    rt = Runtime(mission(until, messages), registry, record=record)
    result = asyncio.run(rt.run())
    if result.status != "succeeded":
        raise RuntimeError(f"the benchmark mission did not succeed: {result.status}: {result.reasons}")
    names = {f"a{i}" for i in range(N_AGENTS)}
    steps = sum(a.steps for a in result.agents if a.name in names)
    received = sum(getattr(s.instance, "received", 0) for s in rt._slots)
    out = {"rtf": result.real_time_factor, "sim_time": result.sim_time, "wall_time": result.wall_time,
           "steps": steps, "received": received, "deadline_misses": result.deadline_misses,
           "recorded": result.recorded}
    if record is not None:
        out["record_bytes"] = record.stat().st_size
        record.unlink()
    return out


# -- report -----------------------------------------------------------------------


def main() -> None:
    ap = bench_parser(__doc__, "a short run")
    args = ap.parse_args()
    core = pin(args.core)
    until = 20.0 if args.quick else 200.0
    reps = 2 if args.quick else 5
    registry = Registry.from_entry_points()

    with tempfile.TemporaryDirectory(prefix="eaauvs-bench-") as tmp:
        configs: dict[str, Callable[[], dict[str, Any]]] = {
            "proto_nomsg": lambda: run_proto(until, messages=False),
            "proto_msg": lambda: run_proto(until, messages=True),
            "framework_nomsg": lambda: run_framework(registry, until, messages=False, record_dir=None),
            "framework": lambda: run_framework(registry, until, messages=True, record_dir=None),
            "framework_record": lambda: run_framework(registry, until, messages=True, record_dir=Path(tmp)),
        }
        run_proto(2.0, True)  # warm-up (imports, first-call paths), not counted
        run_framework(registry, 2.0, True, None)
        runs: dict[str, list[dict[str, Any]]] = {k: [] for k in configs}
        names = list(configs)
        for r in range(reps):
            k = r % len(names)
            for name in names[k:] + names[:k]:  # rotate the order each round
                gc.collect()
                runs[name].append(configs[name]())

    rtf = {k: median(x["rtf"] for x in v) for k, v in runs.items()}
    expected = (int(until * RATE_HZ) + 1) * N_AGENTS  # steps at t = 0, dt, ..., until
    figures: dict[str, Any] = {
        "until_s": until, "repetitions": reps, "agents": N_AGENTS, "rate_hz": RATE_HZ,
        "expected_steps": expected,
        "median_rtf": rtf,
        "ratio_framework_to_proto_msg": rtf["framework"] / rtf["proto_msg"],
        "ratio_framework_nomsg_to_proto_nomsg": rtf["framework_nomsg"] / rtf["proto_nomsg"],
        "ratio_record_to_framework": rtf["framework_record"] / rtf["framework"],
        "runs": runs,
    }
    f = runs["framework"][-1]
    print(f"runtime benchmark ({'quick' if args.quick else 'full'}): {N_AGENTS} agents at {RATE_HZ:g} Hz,"
          f" {until:g} s simulated, median of {reps}, pinned to core {core}\n")
    label = {
        "proto_nomsg": "prototype, no messages",
        "proto_msg": "prototype, 1 pydantic message per step",
        "framework_nomsg": "framework, agents without messages",
        "framework": "framework, 1 bus message per step",
        "framework_record": "framework + MCAP recording",
    }
    rows = []
    for k in names:
        vals = [x["rtf"] for x in runs[k]]
        ref = rtf["proto_msg"] if k in ("framework", "framework_record", "proto_msg") else rtf["proto_nomsg"]
        rows.append([label[k], rtf[k], min(vals), max(vals), rtf[k] / ref,
                     "yes" if k == "framework" and rtf[k] >= GOAL_RTF else ("no" if k == "framework" else "")])
    print(table(["configuration", "x real time", "min", "max", "/ prototype", f">= {GOAL_RTF:g}x"], rows))
    print(f"\nframework run: {f['steps']} agent steps (expected {expected}), {f['received']} messages"
          f" received, {f['deadline_misses']} deadline misses")
    write_json(args.json, {"benchmark": "runtime", "quick": args.quick, "machine": machine(), "core": core,
                           **figures})


if __name__ == "__main__":
    main()
