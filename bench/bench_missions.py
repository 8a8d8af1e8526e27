"""Benchmark of whole missions: the real-time factor on the simulated clock, every agent in the loop.

Each mission runs in this process as ``eaauvs run`` runs it (``load_mission``,
then :class:`eaauvs._runtime.Runtime` on the simulated clock, a Zenoh peer on a
free loopback port, recording off), pinned to one core with Zenoh's threads.
The figure is ``MissionResult.real_time_factor``: simulated time over the wall
time of ``Runtime.run`` (agent setup and the Zenoh session included), the
median of ``--repeats`` runs after one warm-up run of each mission (the
warm-up loads numba's cache and the camera texture, once per process). The
missions are run round-robin, the order rotated each round. The CPU-time
factor (simulated time over this process's CPU time during the run) is given
beside it: on a shared machine it moves less than the wall-clock one.

``--breakdown`` adds one more run of each mission with timers around the
parts (the plant's integration, each sensor's measurement, each agent's steps
and samples), each part's time exclusive of the parts it calls; what is left
is the runtime, the bus and asyncio. ``--camera``
times the camera's render alone: the frames of one run (state, environment,
active faults) rendered again by a fresh camera, ``--repeats`` passes.

Goals: ``hull-inspection`` at least 30x real time with the camera at
10 Hz, ``torpedo-survey`` at least 100x, ``alpha-equivalent`` (MOOS-IvP's s1_alpha
side by side) at least 600x.

Usage::

    python bench/bench_missions.py [missions ...] [--repeats N] [--breakdown] [--camera] [--quick] [--json FILE]
                                   [--core N]
"""

from __future__ import annotations

import asyncio
import functools
import gc
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import bench_parser, free_port, machine, median, pin, run_loop, table, write_json  # noqa: E402

GOALS = {"hull-inspection": 30.0, "torpedo-survey": 100.0, "alpha-equivalent": 600.0}
DEFAULT = ["missions/hull-inspection.yaml"]


def run_mission(path: Path, registry: Any, until: float | None = None) -> dict[str, Any]:
    """One run, in this process: the mission's result and the CPU time it took."""
    from eaauvs._mission import load_mission
    from eaauvs._runtime import Runtime

    mission = load_mission(path, registry)
    runtime = Runtime(mission, registry, until=until, record=None, listen=[f"tcp/127.0.0.1:{free_port()}"],
                      handle_signals=False)
    gc.collect()
    c0 = time.process_time()
    result = run_loop(runtime.run())
    cpu = time.process_time() - c0
    return {"status": result.status, "sim_s": result.sim_time, "wall_s": result.wall_time,
            "rtf": result.real_time_factor, "cpu_s": cpu, "rtf_cpu": result.sim_time / cpu if cpu > 0 else 0.0}


# -- the breakdown: timers around the parts ---------------------------------------------------


class Timers:
    """Wall time per part, exclusive: a part's time leaves out the parts it calls (the plant's tick leaves out
    its sensors' measurements and the perception its samples reach, which are timed as parts of their own).
    A part includes whatever its publications reach synchronously that is not itself a part (the
    representation database, the diagnostic's inbox, the safety envelope's checks)."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._undo: list[Callable[[], None]] = []
        self._stack: list[list[Any]] = []  # [part, time of the parts it called so far]

    def wrap(self, owner: Any, attr: str, part: str | Callable[[Any], str]) -> None:
        """Time ``owner.attr`` (a method) as ``part`` (or ``part(self)``, the instance's part name)."""
        original = owner.__dict__[attr]
        total, calls, perf, stack = self.total, self.calls, time.perf_counter, self._stack

        if asyncio.iscoroutinefunction(original):
            raise TypeError(f"{owner.__name__}.{attr} is a coroutine function: time its synchronous parts")

        @functools.wraps(original)
        def timed(obj, *args, **kwargs):
            name = part if isinstance(part, str) else part(obj)
            if stack and stack[-1][0] == name:  # a part that calls itself (a subclass's rk4 through super())
                return original(obj, *args, **kwargs)
            entry = [name, 0.0]
            stack.append(entry)
            w0 = perf()
            try:
                return original(obj, *args, **kwargs)
            finally:
                elapsed = perf() - w0
                stack.pop()
                total[name] += elapsed - entry[1]
                calls[name] += 1
                if stack:
                    stack[-1][1] += elapsed

        setattr(owner, attr, timed)
        self._undo.append(lambda: setattr(owner, attr, original))

    def undo(self) -> None:
        for u in reversed(self._undo):
            u()
        self._undo.clear()


def instrument(timers: Timers) -> None:
    """Timers on the plant's tick and integration, every sensor's measure, perception samples, agent steps."""
    import eaauvs._agent as agent
    import eaauvs._perception as perception
    import eaauvs._plant as plant
    import eaauvs._rigid_body as rigid_body
    from eaauvs._sensor import Sensor

    timers.wrap(plant.Plant, "step", "plant tick: the rest (truth, publishing, inputs)")
    seen: set[type] = set()
    for mod_name in [m for m in sys.modules if m.startswith(("vehicles.", "agents.", "eaauvs."))]:
        for obj in list(vars(sys.modules[mod_name]).values()):
            if not isinstance(obj, type) or obj in seen:
                continue
            seen.add(obj)
            if issubclass(obj, rigid_body.RigidBody):
                for attr in ("rk4", "integrate_tick"):
                    if attr in obj.__dict__:
                        timers.wrap(obj, attr, "plant: integration")
            elif issubclass(obj, Sensor) and obj is not Sensor and "measure" in obj.__dict__:
                timers.wrap(obj, "measure", lambda s: f"sensor: {s.name}")
            elif mod_name.startswith("vehicles.forces.") and "advance" in obj.__dict__:
                timers.wrap(obj, "advance", "plant: integration")
            elif (issubclass(obj, agent.Agent) and not issubclass(obj, agent.Vehicle) and "step" in obj.__dict__
                  and not asyncio.iscoroutinefunction(obj.__dict__["step"])):
                timers.wrap(obj, "step", lambda a: f"agent: {a.ctx.name}")
    timers.wrap(perception.PerceptionAgent, "process", lambda a: f"perception: {a.ctx.name}")


def breakdown(path: Path, registry: Any) -> dict[str, Any]:
    """One instrumented run: the exclusive wall time of each part."""
    from eaauvs._mission import load_mission
    from eaauvs._runtime import Runtime

    timers = Timers()
    instrument(timers)
    try:
        mission = load_mission(path, registry)
        runtime = Runtime(mission, registry, record=None, listen=[f"tcp/127.0.0.1:{free_port()}"],
                          handle_signals=False)
        result = run_loop(runtime.run())
    finally:
        timers.undo()
    return {"sim_s": result.sim_time, "wall_s": result.wall_time, "parts_s": dict(timers.total),
            "calls": dict(timers.calls)}


def camera_frames(path: Path, registry: Any, repeats: int) -> dict[str, Any] | None:
    """The camera's render alone, per frame: one run captures every frame's state, environment and active
    faults; they are rendered again ``repeats`` times by a fresh camera of the same parameters."""
    from vehicles.sensors.camera import Camera

    captured: list[tuple[Any, Any, dict[int, Any], Any]] = []
    original = Camera.render

    def render(self, state, env):
        captured.append((self.params, state, dict(self._active), env))
        return original(self, state, env)

    Camera.render = render  # type: ignore[method-assign]
    try:
        run_mission(path, registry)
    finally:
        Camera.render = original  # type: ignore[method-assign]
    if not captured:
        return None
    cam = Camera(captured[0][0])
    per_frame: list[float] = []
    for _ in range(repeats + 1):  # the first pass warms up
        w0 = time.perf_counter()
        for params, state, active, env in captured:
            cam._active = active
            cam.render(state, env)
        per_frame.append((time.perf_counter() - w0) / len(captured))
    return {"frames": len(captured), "dark": sum(1 for c in captured if c[2]),
            "render_ms": [1e3 * v for v in per_frame[1:]], "median_render_ms": 1e3 * median(per_frame[1:])}


def main() -> int:
    ap = bench_parser(__doc__, "one repeat of 10 simulated seconds (figures not the reference)")
    ap.add_argument("missions", nargs="*", default=DEFAULT, help="mission files (default: hull-inspection)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per mission (default 5)")
    ap.add_argument("--breakdown", action="store_true", help="one more, instrumented run: where the time goes")
    ap.add_argument("--camera", action="store_true", help="the camera's render alone, over a run's frames")
    args = ap.parse_args()
    core = pin(args.core)
    from eaauvs._registry import Registry

    registry = Registry.from_entry_points()
    paths = [Path(m) if Path(m).is_absolute() else ROOT / m for m in args.missions]
    until = 10.0 if args.quick else None
    repeats = 1 if args.quick else args.repeats
    names = [p.stem for p in paths]
    runs: dict[str, list[dict[str, Any]]] = {n: [] for n in names}
    for p in paths:  # warm-up: numba's cache, the camera texture, imports
        run_mission(p, registry, until=min(until or 2.0, 2.0))
    for k in range(repeats):
        order = paths[k % len(paths):] + paths[:k % len(paths)]
        for p in order:
            r = run_mission(p, registry, until=until)
            runs[p.stem].append(r)
            print(f"  round {k + 1}: {p.stem:<22} {r['status']:<9} {r['sim_s']:6.1f} s simulated in "
                  f"{r['wall_s']:6.2f} s wall: x{r['rtf']:.1f} (CPU x{r['rtf_cpu']:.1f})", flush=True)
    rows, figures = [], {}
    for n in names:
        rtf = median(r["rtf"] for r in runs[n])
        cpu = median(r["rtf_cpu"] for r in runs[n])
        goal = GOALS.get(n)
        met = "-" if goal is None or args.quick else ("yes" if rtf >= goal else "no")
        rows.append((n, runs[n][0]["status"], median(r["sim_s"] for r in runs[n]), median(r["wall_s"] for r in runs[n]),
                     rtf, min(r["rtf"] for r in runs[n]), max(r["rtf"] for r in runs[n]), cpu,
                     "-" if goal is None else f">= {goal:g}", met))
        figures[n] = {"median_rtf": rtf, "median_rtf_cpu": cpu, "goal": goal, "runs": runs[n]}
    print(f"\nmissions on core {core}, {repeats} runs each (median, [min-max]):\n")
    print(table(("mission", "status", "sim s", "wall s", "x real time", "min", "max", "x (CPU time)", "goal", "met"),
                rows))
    if args.breakdown:
        for p in paths:
            b = breakdown(p, registry)
            figures[p.stem]["breakdown"] = b
            sim, wall = b["sim_s"], b["wall_s"]
            shown = dict(b["parts_s"])
            shown["runtime, bus, asyncio (the rest)"] = wall - sum(shown.values())
            print(f"\nbreakdown of {p.stem} ({sim:.1f} s simulated in {wall:.2f} s wall, x{sim / wall:.1f}):\n")
            rows = [(k, v * 1e3 / sim, 100.0 * v / wall) for k, v in sorted(shown.items(), key=lambda kv: -kv[1])]
            print(table(("part", "ms per simulated s", "% of wall"), rows))
    if args.camera:
        for p in paths:
            c = camera_frames(p, registry, repeats)
            if c is not None:
                figures[p.stem]["camera"] = c
                print(f"\ncamera render of {p.stem}: {c['median_render_ms']:.3f} ms a frame (median of {repeats} passes"
                      f" over its {c['frames']} frames, {c['dark']} with the lamps failed)")
    write_json(args.json, {"machine": machine(), "core": core, "repeats": repeats, "quick": args.quick,
                           "missions": figures})
    return 0


if __name__ == "__main__":
    sys.exit(main())
