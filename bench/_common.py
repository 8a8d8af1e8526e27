"""Helpers shared by the benchmark scripts (not part of the eaauvs package).

Conventions: figures are medians (and p99 for latencies) of samples taken in
the same run; comparisons are ratios of figures measured side by side, so that
the noise of a shared machine hits both sides alike.
"""

from __future__ import annotations

import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterable, Sequence

import zenoh


def bench_parser(description: str | None, quick_help: str = "a short run (figures not the reference)"):
    """The options every benchmark takes: --quick, --json FILE and --core N."""
    import argparse

    ap = argparse.ArgumentParser(description=(description or "").split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=quick_help)
    ap.add_argument("--json", metavar="FILE", help="write the figures and the machine to FILE")
    ap.add_argument("--core", type=int, default=0, help="the core to pin this process to (default 0)")
    return ap


def pin(core: int | None) -> int | None:
    """Pin this process (the calling thread and every thread it starts later) to one core.

    Call it before opening a Zenoh session, so that Zenoh's threads inherit the
    mask. Returns the core used, or None when pinning is not possible.
    """
    if core is None or not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if not allowed:
        return None
    chosen = core if core in allowed else allowed[core % len(allowed)]
    os.sched_setaffinity(0, {chosen})
    return chosen


def run_loop(main: Any) -> Any:
    """Run a mission's coroutine as ``eaauvs run`` does: on ``eaauvs._event_loop``'s event loop, or on asyncio's in a
    checkout from before that module (``bench_torpedo_missions.py --tree`` runs such trees too)."""
    try:
        from eaauvs._event_loop import run
    except ImportError:
        import asyncio

        run = asyncio.run
    return run(main)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def zenoh_config(listen: Sequence[str] = (), connect: Sequence[str] = ()) -> zenoh.Config:
    """A locked-down peer configuration: no multicast scouting, explicit loopback endpoints."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return cfg


def wait_until(predicate, timeout: float, what: str) -> None:
    """Poll ``predicate`` (e.g. a publisher's matching status) for at most ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.001)


def quantile(values: Sequence[float], q: float) -> float:
    """The q-quantile (0..1) by the nearest-rank method."""
    if not values:
        return float("nan")
    s = sorted(values)
    k = min(len(s) - 1, max(0, int(round(q * len(s) + 0.5)) - 1))
    return s[k]


def median(values: Iterable[float]) -> float:
    v = list(values)
    return statistics.median(v) if v else float("nan")


def latency_summary_us(samples_ns: Sequence[int]) -> dict[str, float]:
    us = [x / 1000.0 for x in samples_ns]
    return {"n": len(us), "median_us": median(us), "p99_us": quantile(us, 0.99),
            "min_us": min(us) if us else float("nan")}


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    info: dict[str, Any] = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "nproc": os.cpu_count(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "argv": [Path(sys.argv[0]).as_posix()] + sys.argv[1:],
    }
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=5).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                info["cpu"] = line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        from importlib.metadata import version
        info["eclipse-zenoh"] = version("eclipse-zenoh")
        info["pydantic"] = version("pydantic")
    except Exception:  # metadata missing: not worth failing a benchmark over
        pass
    return info


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A plain text table, columns aligned."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            if v != v:
                return "-"
            if abs(v) >= 1000:
                return f"{v:,.0f}"
            if abs(v) >= 100:
                return f"{v:.0f}"
            if abs(v) >= 10:
                return f"{v:.1f}"
            return f"{v:.2f}"
        return str(v)
    cells = [[cell(v) for v in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    for r in cells:
        out.append("  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))))
    return "\n".join(out)


def write_json(path: str | None, data: dict[str, Any]) -> None:
    if path:
        Path(path).write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
        print(f"\nfigures written to {path}")
