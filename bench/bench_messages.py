"""Benchmark of the message builders (``make_*``) and of the simulated sensors' samples.

Each figure is the median over repeats of the mean CPU time (this thread's) of one call, in us, with plain
arguments of the kind the plant, the sensors and the agents pass. ``--baseline DIR`` measures another tree
of the code as well (a git worktree of an older commit, say) and reports both medians and their ratio (this
tree / the baseline), taken so that a shared machine's noise hits both alike: the builders of both trees in
this process, timed in turn repeat by repeat; the sensors (which need a whole tree) in subprocesses, the two
trees alternating.

Usage::

    python bench/bench_messages.py [--quick] [--baseline DIR] [--rounds N] [--json FILE]
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import statistics
import subprocess
import sys
import time
import timeit
import types
from pathlib import Path
from typing import Any, Callable

REPO = Path(__file__).resolve().parent.parent
CPU = time.thread_time  # this thread's CPU time: on a shared machine, time spent descheduled does not count


def _message_modules(tree: Path | None) -> tuple[Any, Any]:
    """``eaauvs._messages`` and ``eaauvs._sensor_messages``: this process's, or those of another tree, loaded
    as a package of their own (only these two modules run, so both trees' builders share one process)."""
    if tree is None:
        from eaauvs import _messages, _sensor_messages

        return _messages, _sensor_messages
    name = f"_baseline_{abs(hash(str(tree)))}"
    package = types.ModuleType(name)
    package.__path__ = [str(tree / "eaauvs")]
    sys.modules[name] = package
    return importlib.import_module(f"{name}._messages"), importlib.import_module(f"{name}._sensor_messages")


def _builders(tree: Path | None = None) -> dict[str, Callable[[], Any]]:
    m, s = _message_modules(tree)

    v = (0.1, -0.2, 9.75)
    ctx = m.make_context(1.0)
    value = {"depth": 3.25, "rate": 0.01, "source": "pressure"}
    eta, nu = (1.0, 2.0, 3.0, 0.01, 0.02, 0.3), (1.2, 0.01, 0.0, 0.0, 0.001, 0.02)
    state = {"n_rpm": 1500.0, "rudder_rad": 0.01, "stern_plane_rad": -0.02}
    return {
        "make_context (stamp only)": lambda: m.make_context(1.0),
        "make_context (every field)": lambda: m.make_context(1.0, v, 3.0, v, 12.0),
        "make_representation": lambda: m.make_representation("depth", "depth", 1.0, 7, value, 0.9, ctx),
        "make_command": lambda: m.make_command(1.0, 0.25, "autopilot", "rad"),
        "make_setpoint": lambda: m.make_setpoint(1.0, "depth", 5.0, "decision", "survey"),
        "make_prediction": lambda: m.make_prediction(1.0, "survey", "depth", "depth", 5.0, 1.5, 0.5),
        "make_truth": lambda: m.make_truth(1.0, eta, nu, state),
        "make_imu_sample": lambda: s.make_imu_sample(1.0, v, v, v),
        "make_pressure_sample": lambda: s.make_pressure_sample(1.0, 131000.0),
        "make_dvl_sample": lambda: s.make_dvl_sample(1.0, True, v, 12.0),
        "make_sonar_sample": lambda: s.make_sonar_sample(1.0, 4.5),
        "make_encoder_sample": lambda: s.make_encoder_sample(1.0, 10, -11, 0.5, -0.5, 4096),
        "make_battery_sample": lambda: s.make_battery_sample(1.0, 16.4, 3.7, 0.5),
        "make_leak_sample": lambda: s.make_leak_sample(1.0, False, 0.01),
        "make_internal_pressure_sample": lambda: s.make_internal_pressure_sample(1.0, 101325.0),
        "make_ins_sample": lambda: s.make_ins_sample(1.0, v, v, v, v, 0.5),
    }


def _sensors() -> dict[str, Callable[[], Any]]:
    """One sample of each sensor, on a wandering vehicle's states taken in turn."""
    import numpy as np

    from eaauvs._environment import Environment
    from eaauvs._rigid_body import RigidBody, initial_state
    from eaauvs._sensor import build_sensors
    from vehicles.sensors.dvl import Dvl
    from vehicles.sensors.encoders import WheelEncoders
    from vehicles.sensors.imu import Imu
    from vehicles.sensors.ins import Ins, InsParams
    from vehicles.sensors.power import Battery
    from vehicles.sensors.pressure import PressureSensor
    from vehicles.sensors.sonar import Sonar

    body = RigidBody(50.0, (0.0, 0.0, 0.02), np.diag((1.0, 5.0, 5.0)), np.diag((5.0, 40.0, 40.0, 0.5, 5.0, 5.0)))
    env = Environment(bottom_depth=30.0)
    states = []
    for k in range(512):
        x = initial_state((0.01 * k, 0.0, 20.0 + math.sin(0.01 * k)), (0.01, 0.02, 0.003 * k),
                          (1.2, 0.01, 0.0, 0.0, 0.001, 0.02))
        states.append(body.state(0.01 * k, x, env, {"wheel_left_angle_rad": 0.37 * k,
                                                    "wheel_right_angle_rad": -0.41 * k,
                                                    "wheel_left_speed_rad_s": 0.5, "wheel_right_speed_rad_s": -0.5}))
    made = build_sensors([Imu(), PressureSensor(), Dvl(), WheelEncoders(), Sonar(), Battery(),
                          Ins(InsParams(enabled=True))], {}, [], np.random.default_rng(1))
    out = {}
    for sensor in made:
        it = [0]

        def one(sensor: Any = sensor, it: list[int] = it) -> Any:
            i = it[0] = (it[0] + 1) % len(states)
            if i == 0:  # times start again: a new sensor of the same kind, so that dt stays positive
                sensor.__init__(sensor.params, sensor.name)
                sensor.rng = np.random.default_rng(1)
            return sensor.sample(states[i], env)
        out[f"{sensor.name}.sample"] = one
    return out


def _timings(quick: bool) -> tuple[int, int]:
    return (2000, 5) if quick else (20000, 9)


def measure(quick: bool, sensors: bool = True) -> dict[str, float]:
    """us per call, the median over repeats, for every builder (and sensor)."""
    number, repeat = _timings(quick)
    cases = {**_builders(), **(_sensors() if sensors else {})}
    out = {}
    for name, fn in cases.items():
        fn()
        times = timeit.repeat(fn, number=number, repeat=repeat, timer=CPU)
        out[name] = statistics.median(times) / number * 1e6
    return out


def measure_builders_against(baseline: Path, quick: bool) -> tuple[dict[str, float], dict[str, float]]:
    """The builders of this tree and of ``baseline`` in this process, timed in turn, repeat by repeat: us per
    call, the medians."""
    number, repeat = _timings(quick)
    ours, theirs = _builders(), _builders(baseline)
    a: dict[str, list[float]] = {n: [] for n in ours}
    b: dict[str, list[float]] = {n: [] for n in ours}
    for _ in range(repeat):
        for name in ours:
            for fn, out in ((ours[name], a), (theirs[name], b)):
                fn()
                out[name].append(timeit.timeit(fn, number=number, timer=CPU) / number * 1e6)
    return ({n: statistics.median(v) for n, v in a.items()}, {n: statistics.median(v) for n, v in b.items()})


def _run(tree: Path, quick: bool) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--raw", "--sensors-only"] + (["--quick"] if quick else [])
    done = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short run")
    ap.add_argument("--baseline", metavar="DIR", help="another tree of the code to compare with")
    ap.add_argument("--rounds", type=int, default=3, help="alternating runs of each tree (with --baseline)")
    ap.add_argument("--json", metavar="FILE", help="write the figures to FILE")
    ap.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--sensors-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.raw:
        import eaauvs

        us = {n: v for n, v in measure(args.quick).items() if not args.sensors_only or n.endswith(".sample")}
        print(json.dumps({"tree": str(Path(eaauvs.__file__).resolve().parent.parent), "us": us}))
        return
    trees = [REPO] + ([Path(args.baseline).resolve()] if args.baseline else [])
    if not args.baseline:
        med = {REPO: measure(args.quick)}
    else:
        # the builders side by side in this process; the sensors (whole trees) in subprocesses, in turn
        ours, theirs = measure_builders_against(trees[1], args.quick)
        runs: dict[Path, list[dict[str, float]]] = {t: [] for t in trees}
        for _ in range(args.rounds):
            for tree in trees:
                got = _run(tree, args.quick)
                if Path(got["tree"]) != tree:
                    raise SystemExit(f"the run of {tree} imported eaauvs from {got['tree']}")
                runs[tree].append(got["us"])
        sensors = list(runs[REPO][0])
        med = {t: {n: statistics.median(r[n] for r in runs[t]) for n in sensors} for t in trees}
        med = {REPO: {**ours, **med[REPO]}, trees[1]: {**theirs, **med[trees[1]]}}
    names = list(med[REPO])
    result: dict[str, Any] = {"this": {"tree": str(REPO), "us": med[REPO]}}
    width = max(map(len, names))
    if args.baseline:
        base = trees[1]
        result["baseline"] = {"tree": str(base), "us": med[base]}
        print(f"{'':{width}}  {'this us':>9}  {'baseline':>9}  ratio")
        for n in names:
            print(f"{n:{width}}  {med[REPO][n]:9.2f}  {med[base][n]:9.2f}  {med[REPO][n] / med[base][n]:5.2f}")
    else:
        for n in names:
            print(f"{n:{width}}  {med[REPO][n]:9.2f} us")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
