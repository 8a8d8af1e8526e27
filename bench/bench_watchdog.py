"""Benchmark of the watchdog's cost (eaauvs._watchdog).

Rows, each measured against its baseline in the same process, interleaved:

- per-step bookkeeping: the wall clock's periodic loop (``Runtime._periodic``)
  stores when each step starts and clears it after, in a ``try``/``finally``,
  and checks whether the step had overrun. The loop's body with and without
  those lines, around an empty synchronous step, in ns per step;
- wall clock: 10 ``counter`` agents at 50 Hz publishing and receiving, on
  the wall clock, with the watchdog on (``stall_s: 0.5``: the thread wakes
  20 times a second) and off (``stall_s: null``): the process's CPU time per
  second of mission, and the watchdog thread's own CPU time;
- simulated clock: the same agents, simulated, with ``no_progress_s: 10``
  and off: the real-time factor, as the median of the ratios of pairs run
  back to back (synchronous steps on the simulated clock are called by the
  clock, with no bookkeeping; the thread wakes once a second), and the
  thread's own CPU time.

Usage::

    python bench/bench_watchdog.py [--quick] [--json FILE]
"""

from __future__ import annotations

import asyncio
import gc
import sys
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, free_port, machine, median, pin, table, write_json  # noqa: E402

from eaauvs._agent import AgentStats  # noqa: E402
from eaauvs._mission import Mission  # noqa: E402
from eaauvs._registry import Registry  # noqa: E402
from eaauvs._runtime import Runtime  # noqa: E402

N_AGENTS = 10
RATE_HZ = 50.0


# -- the per-step bookkeeping ----------------------------------------------------------------------------------


class _Slot:
    def __init__(self) -> None:
        self.step_w0 = 0.0
        self.stalled = False


def _step() -> None:
    pass


def loop_before(n: int) -> float:
    """The periodic loop's step accounting as it was without the watchdog; ns per step."""
    stats, step, perf = AgentStats(), _step, time.perf_counter
    t0 = time.perf_counter_ns()
    for _ in range(n):
        w0 = perf()
        step()
        stats.step_wall_total_s += perf() - w0
        stats.steps += 1
    return (time.perf_counter_ns() - t0) / n


def loop_with_watchdog(n: int) -> float:
    """The same with the watchdog's bookkeeping, as in ``Runtime._periodic``; ns per step."""
    stats, step, perf, slot = AgentStats(), _step, time.perf_counter, _Slot()
    t0 = time.perf_counter_ns()
    for _ in range(n):
        w0 = perf()
        slot.step_w0 = w0
        try:
            step()
        finally:
            slot.step_w0 = 0.0
        took = perf() - w0
        stats.step_wall_total_s += took
        if slot.stalled:
            raise AssertionError("never")
        stats.steps += 1
    return (time.perf_counter_ns() - t0) / n


# -- missions ------------------------------------------------------------------------------------------------


def mission(until: float, realtime: bool, watchdog: bool) -> Mission:
    agents = [{"type": "counter", "name": f"a{i}", "rate_hz": RATE_HZ,
               "params": {"publish": f"c{i}", "receive": f"c{(i + 1) % N_AGENTS}"}} for i in range(N_AGENTS)]
    wd = {"stall_s": 0.5, "no_progress_s": 10.0} if watchdog else {"stall_s": None, "no_progress_s": None}
    return Mission.model_validate({
        "name": "bench-watchdog", "vehicle": {"type": "idle"}, "agents": agents,
        "clock": {"mode": "realtime" if realtime else "simulated", "until": until, "watchdog": wd},
        "network": {"listen": [f"tcp/127.0.0.1:{free_port()}"]},
    })


def _thread_cpu(name_prefix: str) -> float | None:
    for th in threading.enumerate():
        if th.name.startswith(name_prefix) and th.ident is not None:
            try:
                return time.clock_gettime(time.pthread_getcpuclockid(th.ident))
            except (AttributeError, OSError):
                return None
    return None


def run_mission(registry: Registry, until: float, realtime: bool, watchdog: bool) -> dict[str, Any]:
    thread_cpu: list[float] = []

    def on_progress(sim: float, until_: float, rtf: float) -> None:
        cpu = _thread_cpu("eaauvs-watchdog")
        if cpu is not None:
            thread_cpu.append(cpu)

    rt = Runtime(mission(until, realtime, watchdog), registry, on_progress=on_progress)
    cpu0 = time.process_time()
    result = asyncio.run(rt.run())
    cpu = time.process_time() - cpu0
    if result.status != "succeeded":
        raise RuntimeError(f"the benchmark mission did not succeed: {result.status}: {result.reasons}")
    return {"rtf": result.real_time_factor, "wall_s": result.wall_time, "cpu_s": cpu,
            "cpu_per_s": cpu / result.wall_time, "thread_cpu_s": thread_cpu[-1] if thread_cpu else None,
            "events": result.events}


def main() -> None:
    ap = bench_parser(__doc__, "a short run")
    args = ap.parse_args()
    core = pin(args.core)
    reps = 3 if args.quick else 7
    n = 200_000 if args.quick else 2_000_000
    wall_s = 3.0 if args.quick else 10.0
    sim_s = 50.0 if args.quick else 300.0
    registry = Registry.from_entry_points()

    before, after = [], []
    loop_before(n // 10), loop_with_watchdog(n // 10)  # warm-up
    for r in range(reps * 3):
        gc.collect()
        pair = [(before, loop_before), (after, loop_with_watchdog)]
        for out, fn in (pair if r % 2 == 0 else pair[::-1]):
            out.append(fn(n))
    diffs = [a - b for a, b in zip(after, before)]

    runs: dict[str, list[dict[str, Any]]] = {"wall_on": [], "wall_off": [], "sim_on": [], "sim_off": []}
    run_mission(registry, 1.0, False, True)  # warm-up
    for r in range(reps):
        order = [("wall_on", True, True), ("wall_off", True, False)]
        for name, realtime, on in (order if r % 2 == 0 else order[::-1]):
            gc.collect()
            runs[name].append(run_mission(registry, wall_s, realtime, on))
    for r in range(5 * reps):  # short runs on a noisy machine: more pairs
        order = [("sim_on", False, True), ("sim_off", False, False)]
        for name, realtime, on in (order if r % 2 == 0 else order[::-1]):
            gc.collect()
            runs[name].append(run_mission(registry, sim_s, realtime, on))

    cpu_on = median(x["cpu_per_s"] for x in runs["wall_on"])
    cpu_off = median(x["cpu_per_s"] for x in runs["wall_off"])
    thread = median(x["thread_cpu_s"] / x["wall_s"] for x in runs["wall_on"] if x["thread_cpu_s"] is not None)
    rtf_on = median(x["rtf"] for x in runs["sim_on"])
    rtf_off = median(x["rtf"] for x in runs["sim_off"])
    paired = median(a["rtf"] / b["rtf"] for a, b in zip(runs["sim_on"], runs["sim_off"]))
    sim_thread = median(x["thread_cpu_s"] / x["wall_s"] for x in runs["sim_on"] if x["thread_cpu_s"] is not None)
    figures = {
        "step_ns_before": median(before), "step_ns_with_watchdog": median(after),
        "bookkeeping_ns_per_step": median(diffs),
        "wall_cpu_per_s_on": cpu_on, "wall_cpu_per_s_off": cpu_off, "watchdog_thread_cpu_per_s": thread,
        "sim_rtf_on": rtf_on, "sim_rtf_off": rtf_off, "sim_rtf_paired_ratio": paired,
        "sim_watchdog_thread_cpu_per_s": sim_thread,
        "repetitions": reps, "runs": runs,
    }
    print(f"watchdog benchmark ({'quick' if args.quick else 'full'}), median of {reps} (bookkeeping: of "
          f"{3 * reps} x {n} steps), pinned to core {core}\n")
    rows = [
        ["periodic loop, ns per step", f"{median(before):.1f}", f"{median(after):.1f}",
         f"+{median(diffs):.1f} ns"],
        [f"wall clock, {N_AGENTS} agents at {RATE_HZ:g} Hz: CPU s per s", f"{cpu_off:.4f}", f"{cpu_on:.4f}",
         f"{(cpu_on - cpu_off) * 100:+.2f} % of a core (thread alone {thread * 100:.3f} %)"],
        [f"simulated clock, {N_AGENTS} agents: x real time", f"{rtf_off:.0f}", f"{rtf_on:.0f}",
         f"paired ratio {paired:.3f} (thread alone {sim_thread * 100:.3f} % of a core)"],
    ]
    print(table(["figure", "watchdog off", "watchdog on", "cost"], rows))
    write_json(args.json, {"benchmark": "watchdog", "quick": args.quick, "machine": machine(), "core": core,
                           **figures})


if __name__ == "__main__":
    main()
