"""Benchmark of loading a mission file at the size limit (``eaauvs._yamlsource.MAX_FILE_BYTES``, 1 MiB).

Rows, CPU time (``time.process_time``, best of the rounds), on one pinned core:

- the anchor: PyYAML's pure-Python safe loader on a 100 KiB mission of the same shape;
- ``load_mission`` of the 1 MiB mission (a waypoints task with as many points as fit): parse, source
  positions, validation and preflight.

Figure: the load as a multiple of the anchor. Goal: under 6 (ten times the bytes in under six times the
anchor's time; about 3 on the development machine, where the load takes 1 s, while the pure-Python parser
with the collector running takes 11 to 15 times the anchor for the 1 MiB).

Usage::

    python bench/bench_mission_load.py [--quick] [--json FILE] [--core N]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, machine, pin, table, write_json  # noqa: E402

from eaauvs import Registry  # noqa: E402
from eaauvs._mission import load_mission  # noqa: E402
from eaauvs._yamlsource import MAX_FILE_BYTES  # noqa: E402

HEAD = """\
name: big
vehicle: {type: openrov, name: rov1}
clock: {mode: simulated, until: 60}
agents:
  - type: depth-from-pressure
  - type: heading-from-imu
plan:
  tasks:
    - name: survey
      behaviours:
        - type: waypoints
          params:
            speed: 1.0
            points:
"""


def big_mission(size: int) -> str:
    """A valid mission of at most ``size`` bytes: a waypoints task with as many points as fit."""
    lines, total = [HEAD], len(HEAD)
    for i in range(size):
        line = f"              - [{(i * 37) % 1000 / 10:.1f}, {(i * 53) % 1000 / 10:.1f}]\n"
        if total + len(line) > size:
            break
        lines.append(line)
        total += len(line)
    return "".join(lines)


def best_cpu_s(f, rounds: int) -> float:
    best = float("inf")
    for _ in range(rounds):
        t0 = time.process_time()
        f()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    args = bench_parser(__doc__).parse_args()
    core = pin(args.core)
    rounds = 2 if args.quick else 5
    registry = Registry.from_entry_points()
    small = big_mission(100 * 1024)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.yaml"
        path.write_text(big_mission(MAX_FILE_BYTES))
        anchor = best_cpu_s(lambda: yaml.load(small, Loader=yaml.SafeLoader), rounds)
        load = best_cpu_s(lambda: load_mission(path, registry), rounds)
    rows = [("anchor: PyYAML pure Python, 100 KiB", anchor, 1.0), ("load_mission, 1 MiB", load, load / anchor)]
    print(table(["row", "CPU s", "x anchor"], rows))
    write_json(args.json, {"machine": machine(), "core": core, "anchor_cpu_s": anchor, "load_cpu_s": load,
                           "ratio": load / anchor})


if __name__ == "__main__":
    main()
