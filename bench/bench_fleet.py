"""How the real-time factor scales with the number of vehicles in one process.

For N in 1, 4 and 16, N copies of a mission (vehicles auv1..auvN, every agent of
each in the loop) run together on one simulated clock and one Zenoh session
(:func:`eaauvs._fleet.run_fleet`), on one pinned core. Reported per N, medians
of the repeats: the per-vehicle factor (simulated time / wall time) and the
fleet's (N x that: vehicle-seconds simulated per wall second), and the
fleet's against one vehicle's measured in the same run (1.0: N vehicles cost
exactly N times one; below 1, sharing costs; above, it saves).

Usage::

    python bench/bench_fleet.py [--mission missions/torpedo-survey.yaml] [--until 60] [--sizes 1 4 16]
                                [--repeats 3] [--quick] [--json FILE]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _common import bench_parser, free_port, machine, median, pin, run_loop, table, write_json  # noqa: E402

from eaauvs import Registry, load_mission  # noqa: E402
from eaauvs._fleet import renamed, run_fleet  # noqa: E402
from eaauvs._mission import NetworkSpec  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def run_once(path: Path, n: int, until: float, registry: Registry) -> tuple[float, float]:
    base = load_mission(path, registry)
    fleet = [renamed(base, f"auv{i + 1}") for i in range(n)]
    network = NetworkSpec(listen=[f"tcp/127.0.0.1:{free_port()}"])
    w0 = time.perf_counter()
    results = run_loop(run_fleet(fleet, registry, network=network, until=until))
    wall = time.perf_counter() - w0
    bad = [r for r in results if r.status == "failed" and any("crashed" in x for x in r.reasons)]
    if bad:
        raise SystemExit(f"a vehicle's agent crashed: {bad[0].reasons}")
    sim = max(r.sim_time for r in results)
    return sim, wall


def main() -> int:
    ap = bench_parser(__doc__)
    ap.add_argument("--mission", type=Path, default=REPO / "missions" / "torpedo-survey.yaml")
    ap.add_argument("--until", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    core = pin(args.core)
    registry = Registry.from_entry_points()
    until = 20.0 if args.quick else args.until
    repeats = 1 if args.quick else args.repeats
    run_once(args.mission, 1, 2.0, registry)  # warm up: imports, numba caches
    samples: dict[int, list[float]] = {n: [] for n in args.sizes}
    for _ in range(repeats):
        for n in args.sizes:  # interleaved, so the machine's noise hits every size alike
            sim, wall = run_once(args.mission, n, until, registry)
            samples[n].append(sim / wall)
    one = median(samples[args.sizes[0]]) if args.sizes[0] == 1 else None
    rows, figures = [], {}
    for n in args.sizes:
        per = median(samples[n])
        eff = per * n / one if one else float("nan")  # 1.0: N vehicles cost N times one
        rows.append([n, f"{per:.1f}", f"{per * n:.1f}", f"{eff:.2f}" if one else "-"])
        figures[str(n)] = {"per_vehicle_rtf": per, "fleet_rtf": per * n, "samples": samples[n]}
    print(f"mission {args.mission.name}, {until:g} s simulated per run, {repeats} repeat(s), core {core}")
    print(table(["vehicles", "x real time per vehicle", "vehicle-s per wall-s", "fleet / 1 vehicle"], rows))
    write_json(args.json, {"bench": "fleet", "mission": str(args.mission), "until_s": until,
                           "figures": figures, "machine": machine()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
