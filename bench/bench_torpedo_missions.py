"""Benchmark of the torpedo missions: torpedo-survey, alpha-equivalent (MOOS-IvP s1_alpha side by side,
on the INS) and alpha-full-stack (the same on the IMU, pressure sensor and DVL with their estimation).

The real-time factor on the simulated clock, every agent in the loop, one
pinned core (Zenoh's threads included), recording off: each run is
``bench_missions.run_mission`` (``load_mission``, then ``Runtime.run`` with
a Zenoh peer on a free loopback port), the figure is
``MissionResult.real_time_factor`` (simulated time over the wall time of
``Runtime.run``, session included) and its CPU-time twin, the median of
``--repeats`` runs after one warm-up run of each mission.

``--tree DIR`` runs the same missions from another checkout of the sources
(e.g. ``git worktree add /tmp/base <commit>``) in the same rounds, so that the
before/after ratio is measured under the same load. Every run is then a
child process (``--child``) pinned to the same core; the two trees alternate
within each round, the order rotated round by round.

``--breakdown`` adds one instrumented run per mission (in this process, this
tree): cProfile over ``Runtime.run``, the time attributed to the parts by the
functions' own time (``tottime``) of the files that make them, in ms per
simulated second. cProfile inflates every Python call, so the parts are
shares, not absolute costs; the last column scales them to the uninstrumented
runs' median CPU time.

Goals: torpedo-survey at least 100x real time; alpha-equivalent at
least 600x (MOOS-IvP ran s1_alpha at about 390x here; its clock broke down
above 600x).

Usage::

    python bench/bench_torpedo_missions.py [missions ...] [--repeats N] [--tree DIR] [--breakdown]
                                           [--quick] [--json FILE] [--core N]
"""

from __future__ import annotations

import cProfile
import json
import os
import pstats
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, machine, median, pin, run_loop, table, write_json  # noqa: E402

GOALS = {"torpedo-survey": 100.0, "alpha-equivalent": 600.0}
DEFAULT = ["missions/torpedo-survey.yaml", "missions/alpha-equivalent.yaml", "missions/alpha-full-stack.yaml"]

# the parts of a simulated second, by the file a function lives in (first match wins)
PARTS: list[tuple[str, str]] = [
    ("vehicles/sensors/", "plant: sensors"),
    ("vehicles/", "plant: dynamics, truth, inputs"),
    ("agents/perception/ahrs", "perception: ahrs"),
    ("agents/perception/navigation", "perception: navigation"),
    ("agents/perception/", "perception: others"),
    ("eaauvs/perception", "perception: base (reports, timing)"),
    ("agents/diagnostic", "diagnostic agent"),
    ("agents/decision", "decision agent"),
    ("eaauvs/behaviour", "decision agent"),
    ("agents/behaviours", "decision agent"),
    ("agents/safety", "safety envelope"),
    ("agents/action/", "action agents"),
    ("eaauvs/action", "action agents"),
    ("eaauvs/control", "action agents"),
    ("pydantic", "pydantic (message construction, validation)"),
    ("eaauvs/representations", "runtime: representation database"),
    ("eaauvs/bus", "runtime: bus"),
    ("eaauvs/mailbox", "runtime: mailboxes"),
    ("eaauvs/clock", "runtime: simulated clock"),
    ("eaauvs/", "runtime: supervisor, agent context, other"),
    ("asyncio", "asyncio event loop"),
    ("selectors", "asyncio event loop"),
    ("numpy", "numpy (small-array ops)"),
    ("numba", "numba dispatch"),
]


def _part(filename: str, func: str) -> str:
    name = filename.replace("\\", "/")
    for needle, part in PARTS:
        if needle in name:
            return part
    if filename == "~":  # C functions: attribute by name
        if "validate_python" in func or "pydantic" in func or "to_json" in func:
            return "pydantic (message construction, validation)"
        if "numpy" in func or "linalg" in func or "ufunc" in func or "ndarray" in func or "array" in func:
            return "numpy (small-array ops)"
        if "select" in func or "epoll" in func or "_contextvars" in func:
            return "asyncio event loop"
        if "zenoh" in func:
            return "zenoh"
        return "builtins (other C calls)"
    return "other Python"


def one_run(path: Path, registry: Any, until: float | None) -> dict[str, Any]:
    from bench_missions import run_mission

    return run_mission(path, registry, until=until)


def child(args: Any) -> int:
    """One timed run in this process; prints its figures as JSON on the last line."""
    pin(args.core)
    from eaauvs._registry import Registry

    registry = Registry.from_entry_points()
    path = Path(args.child)
    if args.warm:
        one_run(path, registry, until=2.0)
    r = one_run(path, registry, until=args.until)
    print(json.dumps(r))
    return 0


def spawn(tree: Path, mission: Path, core: int | None, until: float | None, warm: bool) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(mission)]
    if core is not None:
        cmd += ["--core", str(core)]
    if until is not None:
        cmd += ["--until", str(until)]
    if warm:
        cmd.append("--warm")
    out = subprocess.run(cmd, env=env, cwd=str(tree), capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{tree}: {mission.name} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def breakdown(path: Path, registry: Any, rtf_wall: float | None) -> dict[str, Any]:
    import asyncio
    import gc

    from _common import free_port
    from eaauvs._mission import load_mission
    from eaauvs._runtime import Runtime

    mission = load_mission(path, registry)
    runtime = Runtime(mission, registry, record=None, listen=[f"tcp/127.0.0.1:{free_port()}"], handle_signals=False)
    gc.collect()
    prof = cProfile.Profile()
    prof.enable()
    result = run_loop(runtime.run())
    prof.disable()
    st = pstats.Stats(prof)
    parts: dict[str, float] = defaultdict(float)
    for (filename, _line, func), (_cc, _nc, tottime, _ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
        parts[_part(filename, func)] += tottime
    total = sum(parts.values())
    sim = result.sim_time
    scale = (sim / rtf_wall) / total if rtf_wall else None  # the uninstrumented (CPU) time over the profiled one
    return {"sim_s": sim, "profiled_s": total, "parts_s": dict(parts), "scale": scale}


def main() -> int:
    ap = bench_parser(__doc__, "one repeat of 20 simulated seconds (figures not the reference)")
    ap.add_argument("missions", nargs="*", default=DEFAULT, help="mission files (default: the two torpedo missions)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per mission and tree (default 5)")
    ap.add_argument("--tree", type=Path, help="another checkout to run side by side (the 'before')")
    ap.add_argument("--breakdown", action="store_true", help="one more, profiled run per mission: where it goes")
    ap.add_argument("--child", help=argparse_suppress())
    ap.add_argument("--until", type=float, help=argparse_suppress())
    ap.add_argument("--warm", action="store_true", help=argparse_suppress())
    args = ap.parse_args()
    if args.child:
        return child(args)
    core = pin(args.core)
    paths = [Path(m) if Path(m).is_absolute() else ROOT / m for m in args.missions]
    until = 20.0 if args.quick else None
    repeats = 1 if args.quick else args.repeats
    trees = [("after", ROOT)] + ([("before", args.tree.resolve())] if args.tree else [])
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {(t, p.stem): [] for t, _ in trees for p in paths}
    registry = None
    if not args.tree:
        from eaauvs._registry import Registry

        registry = Registry.from_entry_points()
        for p in paths:  # warm-up: numba's cache, imports
            one_run(p, registry, until=2.0)
    jobs = [(t, tree, p) for t, tree in trees for p in paths]
    for k in range(repeats):
        order = jobs[k % len(jobs):] + jobs[:k % len(jobs)]
        for label, tree, p in order:
            mission = tree / p.relative_to(ROOT) if p.is_relative_to(ROOT) else p
            if args.tree:
                r = spawn(tree, mission, core, until, warm=True)
            else:
                r = one_run(p, registry, until=until)
            runs[(label, p.stem)].append(r)
            print(f"  round {k + 1}: {label:<6} {p.stem:<18} {r['status']:<9} {r['sim_s']:6.1f} s simulated in "
                  f"{r['wall_s']:6.2f} s wall: x{r['rtf']:.1f} (CPU x{r['rtf_cpu']:.1f})", flush=True)
    rows, figures = [], {}
    for label, _ in trees:
        for p in paths:
            rs = runs[(label, p.stem)]
            rtf, cpu = median(r["rtf"] for r in rs), median(r["rtf_cpu"] for r in rs)
            goal = GOALS.get(p.stem)
            met = "-" if goal is None or args.quick or label != "after" else ("yes" if rtf >= goal else "no")
            rows.append((p.stem, label, rs[0]["status"], median(r["sim_s"] for r in rs),
                         median(r["wall_s"] for r in rs), rtf, min(r["rtf"] for r in rs),
                         max(r["rtf"] for r in rs), cpu, "-" if goal is None else f">= {goal:g}", met))
            figures.setdefault(p.stem, {})[label] = {"median_rtf": rtf, "median_rtf_cpu": cpu, "goal": goal,
                                                     "runs": rs}
    print(f"\nmissions on core {core}, {repeats} runs each (median, [min-max]):\n")
    print(table(("mission", "tree", "status", "sim s", "wall s", "x real time", "min", "max", "x (CPU time)",
                 "goal", "met"), rows))
    if args.tree:
        print()
        for p in paths:
            a, b = figures[p.stem]["after"], figures[p.stem]["before"]
            ratio = a["median_rtf"] / b["median_rtf"]
            ratio_cpu = a["median_rtf_cpu"] / b["median_rtf_cpu"]
            figures[p.stem]["after_over_before"] = {"rtf": ratio, "rtf_cpu": ratio_cpu}
            print(f"{p.stem}: after / before = {ratio:.2f} (wall), {ratio_cpu:.2f} (CPU time)")
    if args.breakdown:
        from eaauvs._registry import Registry

        registry = registry or Registry.from_entry_points()
        for p in paths:
            rtf = figures[p.stem]["after"]["median_rtf_cpu"]  # CPU time: what a loaded machine distorts least
            b = breakdown(p, registry, rtf)
            figures[p.stem]["breakdown"] = b
            sim, total, scale = b["sim_s"], b["profiled_s"], b["scale"]
            print(f"\nbreakdown of {p.stem} (profiled: {sim:.1f} s simulated in {total:.2f} s of Python and C "
                  f"calls; unprofiled median x{rtf:.1f} in CPU time):\n")
            rows = [(k, 100.0 * v / total, v * 1e3 / sim, (v * scale * 1e3 / sim) if scale else float("nan"))
                    for k, v in sorted(b["parts_s"].items(), key=lambda kv: -kv[1])]
            print(table(("part", "% of time", "ms per sim s (profiled)", "ms per sim s (scaled to the run)"), rows))
    write_json(args.json, {"machine": machine(), "core": core, "repeats": repeats, "quick": args.quick,
                           "tree": str(args.tree) if args.tree else None, "missions": figures})
    return 0


def argparse_suppress() -> str:
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    sys.exit(main())
