"""Before against after: one mission from two checkouts, interleaved, as CPU-time real-time factors.

Each run is a fresh process pinned to one core, started in the checkout's own directory with only that
checkout on ``PYTHONPATH``, so it runs that tree's code and that tree's mission file (a relative path,
``missions/<name>.yaml``, is read from each tree). The process runs the mission twice, as ``eaauvs run``
does (recording off, a Zenoh peer on a free loopback port, on the tree's event loop), and reports the
second run: the first loads numba's cache and the imports. The rounds alternate the trees, so a noisy
machine hits both alike. The figure is simulated time over the process's CPU time during the run.

Usage::

    git worktree add /tmp/before <commit>
    python bench/bench_compare.py missions/torpedo-survey.yaml --before /tmp/before [--after .] [--repeats 3]
        [--core 1] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import median, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import asyncio, json, sys, time
sys.path.insert(0, "bench")
from _common import free_port
from eaauvs.mission import load_mission
from eaauvs.registry import Registry
from eaauvs.runtime import Runtime
try:
    from eaauvs.loop import run
except ImportError:  # a tree from before eaauvs.loop
    run = asyncio.run
registry = Registry.from_entry_points()
out = None
for _ in range(2):
    mission = load_mission(sys.argv[1], registry)
    runtime = Runtime(mission, registry, record=None, listen=[f"tcp/127.0.0.1:{free_port()}"], handle_signals=False)
    c0 = time.process_time()
    result = run(runtime.run())
    cpu = time.process_time() - c0
    out = {"status": result.status, "sim_s": result.sim_time, "cpu_s": cpu, "rtf_cpu": result.sim_time / cpu,
           "rtf": result.real_time_factor}
print(json.dumps(out))
"""


def one(tree: Path, mission: str, core: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run(["taskset", "-c", str(core), sys.executable, "-c", CHILD, mission], cwd=tree,
                          capture_output=True, text=True, env=env, timeout=1800)
    if proc.returncode != 0:
        raise SystemExit(f"the run in {tree} failed (exit {proc.returncode}): {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mission", help="the mission file, relative to each tree (missions/<name>.yaml)")
    ap.add_argument("--before", type=Path, required=True, help="the checkout to compare against")
    ap.add_argument("--after", type=Path, default=ROOT, help="the checkout measured (default: this one)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds, each one run of each tree (default 3)")
    ap.add_argument("--core", type=int, default=1, help="the core to pin every run to (default 1)")
    ap.add_argument("--json", type=Path, default=None, help="write every run's figures here")
    args = ap.parse_args()
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    for name, tree in trees.items():
        if not (tree / args.mission).is_file():
            raise SystemExit(f"--{name} {tree}: no {args.mission} there")
    runs: dict[str, list[dict]] = {k: [] for k in trees}
    for k in range(args.repeats):
        order = list(trees.items()) if k % 2 == 0 else list(trees.items())[::-1]
        for name, tree in order:
            r = one(tree, args.mission, args.core)
            runs[name].append(r)
            print(f"  round {k + 1}: {name:<6} {r['status']:<9} x{r['rtf_cpu']:.1f} (CPU time)", flush=True)
    figures = {name: median(r["rtf_cpu"] for r in rs) for name, rs in runs.items()}
    print(f"\n{args.mission}, {args.repeats} rounds on core {args.core}, medians of the CPU-time factor:")
    print(f"  before ({trees['before']}): x{figures['before']:.1f}")
    print(f"  after  ({trees['after']}): x{figures['after']:.1f}")
    print(f"  after / before: {figures['after'] / figures['before']:.2f}")
    write_json(args.json, {"mission": args.mission, "core": args.core, "runs": runs, "median_rtf_cpu": figures})
    return 0


if __name__ == "__main__":
    sys.exit(main())
