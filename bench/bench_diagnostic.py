"""Benchmark of the diagnostic agent: wall cost of one slow-loop step with 20 representation streams.

Setup: one real bus on a Zenoh peer (loopback, a free port, multicast
scouting off), the representation database, and the ``diagnostic`` agent
with its default parameters (every raw sensor subscribed, none publishing).
Twenty synthetic representation streams are published on that bus between
steps, on a manual simulated clock: 4 at 50 Hz (attitude, heading, twice
each) and 16 at 10 Hz (depth, velocity, altitude, odometry, navigation,
hull_edges and two unknown kinds, twice each), values a sinusoid plus
Gaussian noise, so every check runs on real-looking numbers. That is 180
samples per 0.5 s step.

Rows, each the median over the steps (after a warm-up), on one pinned core:

- step with 20 streams: draining the 180 samples through every per-stream
  check, then the periodic checks (timeouts, cross-checks, trust, verdicts);
- step with an empty inbox: the periodic part alone;
- per sample: (first - second) / samples per step.

Publishing is outside the timed region. Usage::

    python bench/bench_diagnostic.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import math
import sys
import time
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import free_port, machine, median, pin, quantile, table, write_json, zenoh_config  # noqa: E402

from eaauvs._agent import AgentContext, AgentStats  # noqa: E402
from eaauvs._bus import Bus  # noqa: E402
from eaauvs._clock import Activity, Clock, to_ns  # noqa: E402
from eaauvs._messages import AcquisitionContext, Representation  # noqa: E402
from eaauvs._representations import RepresentationDB  # noqa: E402

from agents.diagnostic import Diagnostic, DiagnosticParams  # noqa: E402

ROOT = "eaauvs/bench1"
SLOW_PERIOD = 0.5
FAST = ("attitude", "heading")
SLOW = ("depth", "velocity", "altitude", "odometry", "navigation", "hull_edges", "sonar_image", "plume")
FIELDS = {"attitude": "theta", "heading": "heading", "depth": "depth", "velocity": "u", "altitude": "altitude",
          "odometry": "speed", "navigation": "x", "hull_edges": "brightness", "sonar_image": "x", "plume": "x"}

SCALE = {"hull_edges": 100.0}  # DN: a lit image


class ManualClock(Clock):
    """Simulated time that the benchmark sets itself."""

    simulated = True

    def __init__(self) -> None:
        self.activity = Activity()
        self.t_ns = 0

    def now_ns(self) -> int:
        return self.t_ns

    async def sleep_until_ns(self, t_ns: int) -> None:  # pragma: no cover - never slept on
        raise RuntimeError("the benchmark's clock is set by hand")


def streams() -> list[tuple[str, str, float]]:
    """(kind, source, rate_hz): 4 at 50 Hz and 16 at 10 Hz."""
    out = [(k, f"{k}-{i}", 50.0) for k in FAST for i in range(2)]
    out += [(k, f"{k}-{i}", 10.0) for k in SLOW for i in range(2)]
    assert len(out) == 20
    return out


async def measure(steps: int, warmup: int) -> dict[str, float]:
    port = free_port()
    session = zenoh.open(zenoh_config(listen=[f"tcp/127.0.0.1:{port}"]))
    clock = ManualClock()
    bus = Bus(session, clock, event_key=f"{ROOT}/event/bus")
    reps = RepresentationDB(bus, clock, ROOT)
    ctx = AgentContext(name="diagnostic", type_name="diagnostic", vehicle_root=ROOT, bus=bus, reps=reps,
                       clock=clock, rng=np.random.default_rng(1), period=SLOW_PERIOD, stats=AgentStats())
    agent = Diagnostic(ctx, DiagnosticParams())
    await agent.setup()
    rng = np.random.default_rng(2)
    plan = streams()
    seq = {s: 0 for _, s, _ in plan}
    full: list[float] = []
    empty: list[float] = []
    samples_per_step = 0
    t = 0.0
    try:
        for k in range(warmup + steps):
            # 0.5 s of samples at 10 ms resolution, then one step; then one more step with nothing new
            n = 0
            for i in range(1, 51):
                now = t + i * 0.01
                clock.t_ns = to_ns(now)
                for kind, source, rate in plan:
                    if i % round(100.0 / rate):
                        continue
                    value = SCALE.get(kind, 1.0) * (1.0 + 0.5 * math.sin(0.2 * now) + float(rng.normal(0.0, 0.01)))
                    rep = Representation(kind=kind, source=source, stamp=now, seq=seq[source],
                                         value={FIELDS[kind]: value}, confidence=0.9,
                                         context=AcquisitionContext(stamp=now))
                    seq[source] += 1
                    bus.publish(f"{ROOT}/rep/{kind}/{source}", rep)
                    n += 1
            t += SLOW_PERIOD
            clock.t_ns = to_ns(t)
            gc.collect()
            w0 = time.perf_counter()
            agent.step()
            w1 = time.perf_counter()
            clock.t_ns = to_ns(t + 1e-3)
            agent.step()  # the periodic part alone (nothing arrived in 1 ms)
            w2 = time.perf_counter()
            if k >= warmup:
                full.append(w1 - w0)
                empty.append(w2 - w1)
                samples_per_step = n
        raised = [f"{a.event} {a.subject}" for a in agent.alarms if a.active]
    finally:
        reps.close()
        bus.close()
        session.close()
    return {"steps": steps, "samples_per_step": samples_per_step, "streams": len(plan),
            "step_median_us": median(full) * 1e6, "step_p90_us": quantile(full, 0.9) * 1e6,
            "empty_step_median_us": median(empty) * 1e6,
            "per_sample_us": (median(full) - median(empty)) * 1e6 / max(1, samples_per_step),
            "core_fraction_at_2_hz": median(full) / SLOW_PERIOD, "alarms_raised": raised}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short smoke run (figures not the reference)")
    ap.add_argument("--json", metavar="FILE", help="write the figures and the machine to FILE")
    args = ap.parse_args()
    core = pin(0)
    steps, warmup = (20, 5) if args.quick else (400, 20)
    r = asyncio.run(measure(steps, warmup))
    print(f"diagnostic agent, {r['streams']} representation streams, {r['samples_per_step']} samples per "
          f"{SLOW_PERIOD:g} s step, {steps} steps, core {core}\n")
    print(table(["figure", "value"], [
        ["step with 20 streams, median (us)", r["step_median_us"]],
        ["same, p90 (us)", r["step_p90_us"]],
        ["step with an empty inbox, median (us)", r["empty_step_median_us"]],
        ["per sample (us)", r["per_sample_us"]],
        ["fraction of one core at 2 Hz (%)", 100.0 * r["core_fraction_at_2_hz"]],
        ["alarms raised (expected none)", ", ".join(r["alarms_raised"]) or "none"],
    ]))
    write_json(args.json, {"figures": r, "quick": args.quick, "machine": machine()})
    return 0 if not r["alarms_raised"] else 1


if __name__ == "__main__":
    sys.exit(main())
