"""Benchmark of start-up: how long a command takes before it does its work.

Rows, each a fresh process, measured round-robin (the order rotated each
round) so that the noise of a shared machine hits every row alike:

- ``python -c pass`` and ``python -c "import zenoh"``: the anchors, what any
  Python program and any Zenoh program pay before their first line;
- ``eaauvs --help``;
- ``eaauvs validate missions/default.yaml``;
- ``eaauvs run missions/default.yaml``, to its first sample: until the line
  ``eaauvs: mission 'default' started`` on standard error, printed once every
  agent and the plant have set up, just before the first tick (the process
  is then killed), with numba's cache warm (a first run is made, unmeasured,
  to warm it);
- with ``--cold``: the same run with numba's cache cold (a new, empty
  ``NUMBA_CACHE_DIR`` per run), the first run of a fresh clone.

Figures per row: the median wall time and the median CPU time (user +
system, every thread of the process; for the run, read from /proc at the
``started`` line), and which of the heavy modules the command imported
(from ``sys.modules`` at the end of one extra run). Wall times move with
the machine's load; CPU times much less.

``--tree DIR`` (repeatable) measures the eaauvs of another checkout (its
``eaauvs``, ``agents`` and ``vehicles`` first on ``PYTHONPATH``, its
``missions/default.yaml``) in the same rounds, e.g. the commit before a
change, exported with ``git archive HEAD | tar -x -C DIR``.

Usage::

    python bench/bench_startup.py [--quick] [--cold] [--runs N] [--tree DIR]... [--json FILE] [--core N]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, machine, median, pin, table, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "scipy.linalg", "scipy.optimize", "cv2", "matplotlib", "vehicles", "agents", "pydantic", "numpy",
         "zenoh")
STARTED = "eaauvs: mission "


@dataclass
class Row:
    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    cwd: Path = ROOT
    until_started: bool = False  # measure to the "started" line, then kill
    cold: bool = False  # a fresh NUMBA_CACHE_DIR per run
    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    heavy: str = ""
    notes: list[str] = field(default_factory=list)


def _proc_cpu_s(pid: int) -> float:
    """User + system CPU time of a live process, every thread, from /proc (nan elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime (fields 14, 15)


def _env(row: Row, cache: str | None) -> dict[str, str]:
    env = {**os.environ, **row.env, "PYTHONUNBUFFERED": "1", "COLUMNS": "100"}
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    return env


def to_started(row: Row, env: dict[str, str]) -> tuple[float, float, str]:
    """A run to its ``started`` line, then killed: (wall s, CPU s read from /proc then, standard error)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(row.argv, cwd=row.cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    assert proc.stderr is not None
    for line in proc.stderr:
        lines.append(line)
        if line.startswith(STARTED) and " started " in line:
            break
    wall = time.perf_counter() - t0
    cpu = _proc_cpu_s(proc.pid)
    proc.kill()
    proc.wait()
    if not (lines and lines[-1].startswith(STARTED)):
        raise RuntimeError(f"{row.name}: no 'started' line; standard error:\n{''.join(lines)[-2000:]}")
    return wall, cpu, "".join(lines)


def to_end(row: Row, env: dict[str, str]) -> tuple[float, float, str]:
    """A run to its end: (wall s, CPU s from wait4's resource usage, every thread, standard error)."""
    with tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(row.argv, cwd=row.cwd, env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=err, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        text = err.read()
    if proc.returncode != 0:
        raise RuntimeError(f"{row.name}: exit {proc.returncode}; standard error:\n{text[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime, text


def measure(row: Row) -> tuple[float, float, str]:
    """One run of a row: (wall s, CPU s, standard error); a cold row gets a new, empty numba cache."""
    with tempfile.TemporaryDirectory(prefix="eaauvs-numba-") as tmp:
        env = _env(row, tmp if row.cold else None)
        return to_started(row, env) if row.until_started else to_end(row, env)


#: runs ``eaauvs._cli.main(ARGS)``, then prints the modules the process holds (its last line on stderr)
WRAPPER = """
import sys
from eaauvs._cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
sys.stdout.flush()
print("modules: " + " ".join(sorted(sys.modules)), file=sys.stderr)
"""


def heavy_modules(row: Row) -> str:
    """The heavy packages a row's command imports (a run: to the end of a 0.01 s mission), from ``sys.modules``."""
    if row.argv[1:3] != ["-m", "eaauvs"]:
        return "-"
    args = row.argv[3:] + (["--until", "0.01"] if row.until_started else [])
    proc = subprocess.run([sys.executable, "-c", WRAPPER, *args], cwd=row.cwd, env=_env(row, None),
                          capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    last = proc.stderr.rstrip("\n").rsplit("\n", 1)[-1]
    loaded = set(last.removeprefix("modules: ").split()) if last.startswith("modules: ") else set()
    return ", ".join(h for h in HEAVY if h in loaded) or "none"


def rows_for(tree: Path, label: str, cold: bool) -> list[Row]:
    env = {"PYTHONPATH": os.pathsep.join(p for p in (str(tree), os.environ.get("PYTHONPATH", "")) if p)}
    cli = [sys.executable, "-m", "eaauvs"]
    mission = str(tree / "missions" / "default.yaml")
    rows = [Row(f"{label}eaauvs --help", cli + ["--help"], env, tree),
            Row(f"{label}eaauvs validate missions/default.yaml", cli + ["validate", mission], env, tree),
            Row(f"{label}eaauvs run missions/default.yaml, first sample", cli + ["run", mission, "--no-progress"],
                env, tree, until_started=True)]
    if cold:
        rows.append(Row(f"{label}... first sample, cold numba cache", cli + ["run", mission, "--no-progress"],
                        env, tree, until_started=True, cold=True))
    return rows


def main() -> None:
    ap = bench_parser(__doc__, "3 runs a row (figures not the reference)")
    ap.add_argument("--runs", type=int, default=7, help="runs per row (default 7; the cold row: at most 3)")
    ap.add_argument("--cold", action="store_true", help="also the first sample with a cold numba cache (slow)")
    ap.add_argument("--tree", action="append", type=Path, default=[], metavar="DIR",
                    help="also measure the eaauvs of this checkout (repeatable)")
    args = ap.parse_args()
    core = pin(args.core)
    runs = 3 if args.quick else args.runs

    rows = [Row("python -c pass (anchor)", [sys.executable, "-c", "pass"]),
            Row('python -c "import zenoh" (anchor)', [sys.executable, "-c", "import zenoh"])]
    rows += rows_for(ROOT, "", args.cold)
    for tree in args.tree:
        rows += rows_for(tree.resolve(), f"[{tree.name}] ", args.cold)

    for row in rows:  # warm the file cache and numba's cache; check every command works
        if not row.cold:
            measure(row)
        row.heavy = heavy_modules(row) if not row.cold else ""
    for r in range(runs):
        order = rows[r % len(rows):] + rows[:r % len(rows)]
        for row in order:
            if row.cold and r >= 3:
                continue
            wall, cpu, err = measure(row)
            row.wall.append(wall)
            row.cpu.append(cpu)
            if row.cold and "compiling" not in err:
                row.notes.append("no compiling message")
        print(f"round {r + 1}/{runs} done", file=sys.stderr, flush=True)

    anchor = median(rows[1].cpu)
    out = [[row.name, median(row.wall), median(row.cpu), median(row.cpu) / anchor, row.heavy,
            "; ".join(sorted(set(row.notes)))] for row in rows]
    print(f"\nstart-up, median of {runs} runs a row (cold: at most 3), core {core}; load average "
          f"{os.getloadavg()[0]:.1f}\n")
    print(table(["command", "wall s", "CPU s", "CPU / import zenoh", "heavy imports", "notes"], out))
    write_json(args.json, {"machine": machine(), "core": core, "runs": runs,
                           "rows": [{"name": r.name, "argv": r.argv[1:], "wall_s": r.wall, "cpu_s": r.cpu,
                                     "median_wall_s": median(r.wall), "median_cpu_s": median(r.cpu),
                                     "heavy_imports": r.heavy, "notes": sorted(set(r.notes))} for r in rows]})


if __name__ == "__main__":
    main()
